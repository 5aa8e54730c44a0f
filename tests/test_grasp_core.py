"""plan_grasps: interference with neighbours (cloud and fitted objects), swept approach, boxed-in targets,
the choice of the closest reachable grasp, bad input."""

from __future__ import annotations

import time

import numpy as np
import pytest

from common.messages.grasp import REJECTION_REASONS, GraspReply
from common.messages.sim import BoxSpec
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import lying, request, sampled_cloud, standing

CFG = GraspConfig()
TARGET = ("t", "cylinder", lying(0.54, 0.0, 0.03))


def _plan(req) -> GraspReply:
    rep = plan_grasps(req, CFG)
    assert sum(rep.rejected.values()) + len(rep.grasps) + rep.n_unchecked == rep.n_candidates
    assert set(rep.rejected) <= set(REJECTION_REASONS)
    return rep


def test_a_free_cylinder_gets_ranked_reachable_grasps():
    rep = _plan(request("t", [TARGET]))
    assert rep.ok, rep.reason
    assert 1 <= len(rep.grasps) <= CFG.reach.max_grasps
    g = rep.grasps[0]
    T = g.T_base_hand.to_matrix()
    assert abs(T[:3, 0] @ np.array([1.0, 0.0, 0.0])) >= np.cos(np.radians(45)) - 1e-9  # within the patterns
    assert np.allclose(g.approach_dir, T[:3, 2])
    assert np.allclose(g.T_base_pregrasp.to_matrix()[:3, 3], T[:3, 3] - g.pre_grasp_distance_m * T[:3, 2])
    assert 0.06 < g.opening_m <= 0.1 and np.isclose(g.object_width_m, 0.06, atol=0.03)
    from common.kinematics import tcp_poses
    assert np.allclose(tcp_poses(np.array(g.q_rad)), T, atol=1e-5)  # q_rad reaches the grasp
    assert np.allclose(tcp_poses(np.array(g.q_pregrasp_rad)), g.T_base_pregrasp.to_matrix(), atol=1e-5)
    d = np.array([x.distance_m for x in rep.grasps])
    assert np.all(d - d[0] >= -1e-9)  # nearest first
    assert abs(g.axis_s_m - (-0.06)) < 1e-9  # the axis point nearest the robot


def test_a_finger_that_would_hit_a_neighbouring_cylinder_is_rejected_for_it():
    # a parallel neighbour 75 mm off the target's axis: its surface 15 mm from the target's, where a finger goes
    nb = ("nb", "cylinder", lying(0.54, 0.075, 0.03))
    cloud = sampled_cloud([TARGET, nb], {"cylinder": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15}})
    rep = _plan(request("t", [TARGET], cloud, patterns=["horizontal"], exhaustive=True))
    hits = [r for r in rep.rejections.rows() if r.reason == "hand_cloud"]
    assert hits and any("finger" in r.detail for r in hits)
    assert all(r.count > 0 for r in hits if "points" in r.detail)
    # the same neighbour as a fitted object only (not in the cloud): the exact check names it
    rep = _plan(request("t", [TARGET, nb], sampled_cloud([TARGET], {"cylinder": {
        "shape": "cylinder", "radius_m": 0.03, "length_m": 0.15}}), patterns=["horizontal"], exhaustive=True))
    objs = [r for r in rep.rejections.rows() if r.reason == "hand_object"]
    assert objs and all(r.other == "nb" for r in objs) and any("finger" in r.detail for r in objs)


def test_an_obstacle_above_blocks_the_approach_but_not_the_grasp():
    blob = np.random.default_rng(0).normal([0.54, 0.0, 0.24], 0.01, (300, 3))  # above, beyond the palm
    cloud = np.vstack([sampled_cloud([TARGET], {"cylinder": {"shape": "cylinder", "radius_m": 0.03,
                                                             "length_m": 0.15}}), blob])
    rep = _plan(request("t", [TARGET], cloud, patterns=["horizontal"], exhaustive=True))
    assert rep.rejected.get("approach", 0) > 0
    assert all("swept" in r.detail for r in rep.rejections.rows() if r.reason == "approach")


def test_bin_walls_reject_the_hand():
    near_wall = ("t", "cylinder", lying(0.54, 0.0, 0.03))
    box = BoxSpec(center_xy_m=(0.54, 0.07), inner_size_xy_m=(0.30, 0.08), wall_height_m=0.15)
    rep = _plan(request("t", [near_wall], bin=box, exhaustive=True))
    assert rep.rejected.get("bin_wall", 0) > 0
    assert {r.other for r in rep.rejections.rows() if r.reason == "bin_wall"} <= {"wall_-y", "wall_+y", "wall_-x",
                                                                             "wall_+x"}


def test_a_boxed_in_object_returns_no_grasp_with_counts_by_reason():
    # the target in a closed shell of points 15 mm from its surface on every side
    g = np.linspace(-1, 1, 41)
    A, B = np.meshgrid(g, g)
    face = np.column_stack([A.ravel(), B.ravel(), np.ones(A.size)])
    shell = np.vstack([np.roll(face * s, r, axis=1) for s in (1, -1) for r in range(3)])
    shell = shell * np.array([0.09, 0.045, 0.045]) + np.array([0.54, 0.0, 0.05])
    cloud = np.vstack([sampled_cloud([TARGET], {"cylinder": {"shape": "cylinder", "radius_m": 0.03,
                                                             "length_m": 0.15}}), shell])
    req = request("t", [TARGET], cloud)
    plan_grasps(req, CFG)
    t = time.perf_counter()
    rep = _plan(req)
    dt = time.perf_counter() - t
    assert not rep.ok and not rep.grasps
    assert "no grasp" in rep.reason and "hand_cloud" in rep.reason
    assert sum(rep.rejected.values()) == rep.n_candidates and rep.n_unchecked == 0
    assert rep.rejected["hand_cloud"] > 0
    assert dt < 0.5  # goal 50 ms on 2 quiet cores; loose on a shared machine


def test_the_chosen_grasp_is_the_closest_reachable_one():
    # near end of the target blocked by a neighbour standing there: the choice moves to the next free one
    block = ("b", "square_pillar", standing(0.47, 0.0, 0.075))
    models = {"cylinder": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15},
              "square_pillar": {"shape": "square_pillar", "side_m": 0.04, "length_m": 0.15}}
    req = request("t", [TARGET, block], sampled_cloud([TARGET, block], models), models)
    rep = _plan(req)
    assert rep.ok, rep.reason
    full = _plan(request("t", [TARGET, block], sampled_cloud([TARGET, block], models), models,
                         exhaustive=True, max_grasps=100))
    rejected = {r.candidate for r in full.rejections.rows()}
    assert rejected  # some are blocked or unreachable
    best = full.grasps[0]
    assert rep.grasps[0].candidate == best.candidate  # early stop finds the same best grasp
    # nothing that survived every check is closer (by tie bins), and phi_s breaks the tie
    tie = CFG.reach.tie_m
    rank = CFG.reach.pattern_rank

    def shallow(g) -> bool:  # the shallow copies rank after every full-depth grasp
        return g.backoff_m >= CFG.hand.shallow_backoff_m - 1e-6

    assert not shallow(best)
    for g in full.grasps[1:]:
        if shallow(g):
            continue
        assert g.distance_m >= best.distance_m - 1e-9
        assert g.distance_m > best.distance_m + tie or (rank[g.pattern], g.phi_s_rad) >= (
            rank[best.pattern], best.phi_s_rad)
    depth = [shallow(g) for g in full.grasps]
    assert depth == sorted(depth)
    assert best.distance_m > 0.47  # the blocked near end is not chosen


def test_phi_s_ranking_prefers_least_joint_motion():
    rep = _plan(request("t", [TARGET], ranking="phi_s", max_grasps=5))
    assert rep.ok
    phis = [g.phi_s_rad for g in rep.grasps]
    assert phis == sorted(phis)


@pytest.mark.parametrize("mutate, needle", [
    (lambda r: r.model_copy(update={"target_id": "nope"}), "unknown target id 'nope'"),
    (lambda r: r.model_copy(update={"cloud": np.zeros((0, 3), np.float32)}), "cloud is empty"),
    (lambda r: r.model_copy(update={"cloud": np.full((3, 3), np.nan, np.float32)}), "not finite"),
    (lambda r: r.model_copy(update={"models": {}, "objects": [
        r.objects[0].model_copy(update={"model_id": "teapot"})]}), "unknown model id 'teapot'"),
])
def test_bad_input_is_ok_false_with_the_reason(mutate, needle):
    rep = plan_grasps(mutate(request("t", [TARGET])), CFG)
    assert not rep.ok and needle in rep.reason


def test_rejection_records_carry_candidate_poses_and_round_trip():
    rep = _plan(request("t", [TARGET], exhaustive=True))
    back = GraspReply.model_validate_json(rep.model_dump_json())
    rows = list(back.rejections)
    assert len(rows) == len(rep.rejections) == sum(rep.rejected.values())
    r = rows[0]
    assert r.tcp_position_m is not None and np.isclose(np.linalg.norm(r.approach_dir), 1.0, atol=1e-5)


def test_a_yawed_finger_on_the_target_body_is_rejected_but_axis_parallel_grasps_are_not():
    lax = GraspConfig.model_validate({"hand": {"max_oblique_ratio_round": 2.0}})  # every yaw kept
    rep = plan_grasps(request("t", [TARGET], patterns=["yaw_end"], exhaustive=True), lax)
    own = [r for r in rep.rejections if r.reason == "hand_target"]
    assert own and all(r.other == "t" and "finger" in r.detail for r in own)
    rep = _plan(request("t", [TARGET], patterns=["horizontal", "roll"], exhaustive=True))
    assert "hand_target" not in rep.rejected


def test_a_cylinder_along_a_wall_is_grasped_with_the_tight_clearance_when_the_usual_one_finds_nothing():
    box = BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.4, 0.4), wall_height_m=0.1, wall_thickness_m=0.01)
    req = request("t", [("t", "cylinder", lying(0.54, 0.2 - 0.052, 0.03))], bin=box)  # axis 52 mm from the wall
    no_retry = plan_grasps(req, GraspConfig.model_validate({"hand": {"tight_clearance_m": 0.01}}))
    assert not no_retry.ok and no_retry.rejected.get("bin_wall")  # 10 mm each side: the finger hits the wall
    rep = _plan(req)
    assert rep.ok, rep.reason
    assert all(np.isclose(g.opening_m, 0.07) for g in rep.grasps)  # 60 mm + 5 mm each side
    free = _plan(request("t", [("t", "cylinder", lying(0.54, 0.0, 0.03))], bin=box))
    assert all(np.isclose(g.opening_m, 0.08) for g in free.grasps)  # room enough: the usual 10 mm


def test_a_cylinder_cut_too_obliquely_is_too_wide():
    rep = _plan(request("t", [TARGET], patterns=["yaw_end"], exhaustive=True))
    assert rep.ok and all(g.object_width_m <= CFG.hand.max_oblique_ratio_round * 0.06 + 1e-9 for g in rep.grasps)
    assert rep.rejected.get("too_wide")  # the yaws beyond ~27 deg


def test_shallow_copies_answer_only_when_no_full_depth_grasp_exists():
    # a flat bar 20 mm high right beside the target: a full-depth finger hits it, one backed off 15 mm
    # (fingertips 25 mm up) clears it; the staged search finds the grasp the exhaustive one ranks first
    models = {"cylinder": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15},
              "bar": {"shape": "square_pillar", "side_m": 0.02, "length_m": 0.15}}
    scene = [TARGET, ("bar", "bar", lying(0.54, 0.048, 0.01)), ("bar2", "bar", lying(0.54, -0.048, 0.01))]
    req = request("t", scene, sampled_cloud(scene, models), models, patterns=["horizontal"])
    rep = _plan(req)
    assert rep.ok and rep.search_pass == "shallow", rep.reason
    assert all(np.isclose(g.backoff_m, CFG.hand.shallow_backoff_m) for g in rep.grasps)
    full = _plan(request("t", scene, sampled_cloud(scene, models), models, patterns=["horizontal"],
                         exhaustive=True))
    assert full.search_pass == "both" and full.grasps[0].T_base_hand == rep.grasps[0].T_base_hand
    free = _plan(request("t", [TARGET]))
    assert free.search_pass == "full" and all(g.backoff_m < CFG.hand.shallow_backoff_m for g in free.grasps)


def test_a_fit_inside_a_bin_wall_is_refused_as_no_part():
    """The Euro box's 20 mm near wall (inner face at x = 0.36 m, top at 0.22 m): a pillar fitted along its
    top, half in the wall, is no part (refused at once, the wall named); one resting against the wall's
    inner face, its fit 1 mm into it, is planned as usual."""
    from common.se3 import make_T, rot_x

    box = BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.36, 0.56), wall_height_m=0.22,
                  wall_thickness_m=0.02)
    along_y = rot_x(np.pi / 2)
    phantom = ("t", "square_pillar", make_T(along_y, np.array([0.340, 0.15, 0.20])))
    t0 = time.perf_counter()
    rep = plan_grasps(request("t", [phantom], bin=box), CFG)
    assert not rep.ok and "inside the bin's near wall" in rep.reason and time.perf_counter() - t0 < 0.5
    against = ("t", "square_pillar", make_T(along_y, np.array([0.36 + 0.02 - 0.001, 0.0, 0.02])))
    rep = plan_grasps(request("t", [against], bin=box), CFG)
    assert "wall, not a part" not in rep.reason and rep.n_candidates > 0
