"""plan_path end to end on synthetic scenes: the paper's method (min phi_s branch, direct / sub-target routes),
the held object, the timing limits, and bad input answered as ok=False."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.messages.base import Pose
from common.messages.path import PathObject, PathRequest, SubTarget
from common.messages.sim import BoxSpec, ExecuteRequest
from common.robot import ACC_LIMITS, Q_UPPER, Q_WAIT, VEL_LIMITS
from common.se3 import make_T, rot_x, rot_y
from services.path.config import PathConfig
from services.path.core import plan_path
from services.path.inputs import default_catalogue, ik_branches
from services.path.scenarios import CYLINDER, beam_points, paper_objects, scenario_request, top_grasp
from services.path.scene import build_world, held_checker, transit_checker
from services.path.segments import densify, route_samples
from services.path.sequence import grasp_frames
from services.path.timing import limit_use

SEGMENTS = ["to_pregrasp", "approach", "close", "lift", "to_place", "open", "retreat", "to_wait"]


@pytest.fixture(scope="module")
def cat():
    return default_catalogue(None)


@pytest.fixture(scope="module")
def cfg():
    return PathConfig()


@pytest.fixture(scope="module")
def paper(cat, cfg):
    req = scenario_request(paper_objects(), "cyl_top", cat)
    return req, plan_path(req, cfg, cat)


def test_direct_plan_has_every_segment_in_order(paper):
    req, r = paper
    assert r.ok, r.reason
    assert [s.name for s in r.segments] == SEGMENTS
    assert r.planner == "direct" and r.segments[0].planner == "direct"
    assert [s.planner for s in r.segments if s.name in ("approach", "lift", "retreat")] == ["cartesian"] * 3
    assert all(s.check == "free" for s in r.segments)
    assert [e.command for e in r.gripper] == ["open", "close", "open"]
    close = next(s for s in r.segments if s.name == "close")
    assert r.gripper[1].time_s == pytest.approx(close.t_start_s)
    np.testing.assert_allclose(r.q_rad[0], req.q_current_rad, atol=1e-6)
    np.testing.assert_allclose(r.q_rad[-1], Q_WAIT, atol=1e-6)
    assert r.total_cost_rad == pytest.approx(sum(s.cost_rad for s in r.segments))


def test_the_gripper_opens_to_the_grasp_opening_before_the_approach_and_fully_at_the_place(cat, cfg):
    req = scenario_request(paper_objects(), "cyl_top", cat)
    narrow = req.model_copy(update={"grasps": [g.model_copy(update={"opening_m": 0.08}) for g in req.grasps]})
    r = plan_path(narrow, cfg, cat)
    assert r.ok, r.reason
    approach = next(s for s in r.segments if s.name == "approach")
    assert r.gripper[0].command == "open" and r.gripper[0].width_m == pytest.approx(0.08)
    assert r.gripper[0].time_s <= approach.t_start_s
    assert r.gripper[2].command == "open" and r.gripper[2].width_m is None  # release: fully open
    full = plan_path(req.model_copy(update={"grasps": [g.model_copy(update={"opening_m": 0.1})
                                                       for g in req.grasps]}), cfg, cat)
    assert full.ok and full.gripper[0].width_m is None  # the maximum: the old "open"


def test_min_phi_s_branch_is_chosen(paper):
    req, r = paper
    _, T_pre, _ = grasp_frames(req.grasps[0])
    branches = ik_branches(T_pre, Q_WAIT)
    best_branch, best_q, best_phi = branches[0]
    assert len(branches) > 1 and best_phi < branches[1][2]
    assert r.branch == best_branch == r.segments[0].branch
    assert r.phi_s_rad == pytest.approx(best_phi)
    np.testing.assert_allclose(r.segments[0].q_end_rad, best_q, atol=1e-9)
    # the direct route's cost is the paper's phi_s (Eq. 3) from the waiting posture
    assert r.segments[0].cost_rad == pytest.approx(float(np.abs(best_q - Q_WAIT).sum()))


def test_trajectory_respects_the_scaled_limits(paper, cfg):
    _, r = paper
    t = np.asarray(r.times_s)
    assert np.all(np.diff(t) > 0)
    use = limit_use(t, np.asarray(r.q_rad, dtype=float), VEL_LIMITS * cfg.velocity_scale,
                    ACC_LIMITS * cfg.acceleration_scale)
    assert use.velocity <= 1.0 + 1e-3 and use.acceleration <= 1.0 + 1e-3, use
    assert r.duration_s == pytest.approx(t[-1])


def test_reply_converts_to_an_execute_request(paper):
    _, r = paper
    ex = ExecuteRequest(times_s=r.times_s, q_rad=r.q_rad, gripper=r.gripper, target="cyl_top")
    assert len(ex.q_rad) == len(r.times_s)


def test_a_blocked_direct_route_is_replaced_by_a_sub_target_route(cat, cfg):
    beam = beam_points(z_m=0.35, x_m=0.32, y_range_m=(-0.1, 0.1))
    req = scenario_request(paper_objects(), "cyl_top", cat, extra_points=beam, allow_fallback=False)
    r = plan_path(req, cfg, cat)
    assert r.ok, r.reason
    seg = r.segments[0]
    assert seg.planner == "sub_target" and seg.via and r.planner == "sub_target"
    assert seg.blocked and seg.blocked[0].startswith("direct:")
    # both checked, independently: the direct leg collides, the route taken is free
    world = build_world(np.asarray(req.cloud), req.objects, "cyl_top", cat, cfg)
    chk = transit_checker(world, req.grasps[0].opening_m, cfg)
    q0, q1 = np.array(seg.q_start_rad), np.array(seg.q_end_rad)
    assert chk.check_many(densify(q0, q1, cfg.joint_step_rad, cfg.tcp_step_m)).collides
    via = {v.name: v for v in cfg.sub_targets}
    vq = [ik_branches(via[n].T_base_tcp.to_matrix(), Q_WAIT)[0][1] for n in seg.via]
    assert not chk.check_many(route_samples([q0, *vq, q1], cfg.joint_step_rad, cfg.tcp_step_m)).collides


def _tilted_grasp_scene(cat, with_bin: bool) -> PathRequest:
    """A cylinder along x; the hand tilted 0.5 rad about Y_E, so the lift (back along the approach) drags the
    object's +x end sideways into the bin's far wall 15 mm away, while the hand itself stays clear."""
    obj = PathObject(object_id="cyl", model_id=CYLINDER,
                     T_base_object=Pose.from_matrix(make_T(rot_y(math.pi / 2), np.array([0.54, 0.0, 0.03]))))
    g = top_grasp(obj)
    T = g.T_base_tcp.to_matrix()
    T[:3, :3] = T[:3, :3] @ rot_y(-0.5)
    g = g.model_copy(update={"T_base_tcp": Pose.from_matrix(T)})
    box = BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.18, 0.40), wall_height_m=0.10)
    return scenario_request([obj], "cyl", cat, grasps=[g], bin=box if with_bin else None, allow_fallback=False)


def test_the_held_object_check_catches_a_bin_wall_hit_on_the_way_out(cat):
    cfg = PathConfig(lift_distance_m=0.06, lift_mode="axis")
    assert plan_path(_tilted_grasp_scene(cat, False), cfg, cat).ok
    req = _tilted_grasp_scene(cat, True)
    r = plan_path(req, cfg, cat)
    assert not r.ok
    lifts = [j for j in r.rejections if j.stage == "lift"]
    assert lifts and all("held:cyl hits bin_far" in j.reason for j in lifts)
    # the same lift with the hand alone (no held object) is free: the object is what hits
    world = build_world(np.asarray(req.cloud), req.objects, "cyl", cat, cfg, req.bin)
    T, _, a = grasp_frames(req.grasps[0])
    from services.path.cartesian import straight_line
    from services.path.checker import SceneChecker

    b, q_grasp, _ = ik_branches(T, Q_WAIT)[0]
    line = straight_line(q_grasp, T, -a, 0.06, cfg.cartesian_step_m, cfg.max_ik_jump_rad, b)
    held = held_checker(world, line.q[0], req.grasps[0].opening_m, cfg)
    hit = held.check_many(line.q)
    assert hit.collides and any(h.part == "held:cyl" and h.other == "bin_far" for h in hit.result.hits)
    hand_only = SceneChecker(held.parts[:-1], held.env, 0.0, cfg.table_margin_m)
    assert not hand_only.check_many(line.q).collides


def test_auto_lift_goes_straight_up_when_the_axis_drags_the_object_into_a_wall(cat):
    req = _tilted_grasp_scene(cat, True)
    assert not plan_path(req, PathConfig(lift_distance_m=0.06, lift_mode="axis"), cat).ok
    r = plan_path(req, PathConfig(lift_distance_m=0.06), cat)  # default 'auto': axis, else vertical, ...
    assert r.ok, r.reason
    from common.kinematics import tcp_poses

    lift = next(s for s in r.segments if s.name == "lift")
    T0, T1 = tcp_poses(np.array(lift.q_start_rad)), tcp_poses(np.array(lift.q_end_rad))
    d = T1[:3, 3] - T0[:3, 3]
    # straight up: the 0.06 m of the vertical lift, then on up until the cylinder (lowest point 0 m) clears
    # the 0.10 m rim by rim_clearance_m
    assert np.linalg.norm(d[:2]) < 1e-3 and np.isclose(d[2], 0.10 + PathConfig().rim_clearance_m, atol=2e-3)
    assert not any(j.stage == "lift" for j in r.rejections)  # the fallback is within the lift


def test_the_lift_clears_a_deep_bins_rim_before_any_lateral_move(cat):
    """A cylinder on the floor of a 0.22 m deep box, taken from above: the 0.12 m lift goes on straight up
    until the held part's lowest point is rim_clearance_m over the rim; without a bin it stops at 0.12 m."""
    from common.kinematics import tcp_poses

    obj = PathObject(object_id="cyl", model_id=CYLINDER,
                     T_base_object=Pose.from_matrix(make_T(rot_y(math.pi / 2), np.array([0.54, 0.0, 0.03]))))
    box = BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.36, 0.56), wall_height_m=0.22,
                  wall_thickness_m=0.02)
    rises = []
    for b in (box, None):
        r = plan_path(scenario_request([obj], "cyl", cat, grasps=[top_grasp(obj)], bin=b, allow_fallback=False),
                      PathConfig(), cat)
        assert r.ok, r.reason
        lift = next(s for s in r.segments if s.name == "lift")
        T0, T1 = tcp_poses(np.array(lift.q_start_rad)), tcp_poses(np.array(lift.q_end_rad))
        assert np.linalg.norm(T1[:2, 3] - T0[:2, 3]) < 1e-3  # straight up
        rises.append(T1[2, 3] - T0[2, 3])
        place = next(s for s in r.segments if s.name == "to_place")
        np.testing.assert_allclose(place.q_start_rad, lift.q_end_rad, atol=1e-6)  # the transfer starts there
    assert np.isclose(rises[0], 0.22 + PathConfig().rim_clearance_m, atol=2e-3)
    assert np.isclose(rises[1], PathConfig().lift_distance_m, atol=1e-3)


@pytest.mark.parametrize("case", ["place", "sub_target_limits", "nan_cloud", "target", "model"])
def test_bad_input_is_ok_false_with_the_reason(cat, cfg, case):
    objs = paper_objects()
    kw: dict = {}
    if case == "place":
        kw["T_base_place"] = Pose(position_m=(2.0, 0.0, 0.3))
    elif case == "sub_target_limits":
        kw["sub_targets"] = [SubTarget(name="bad", q_rad=tuple(float(x) for x in Q_UPPER + 0.1))]
    req = scenario_request(objs, "cyl_top", cat, **kw)
    if case == "nan_cloud":
        cloud = np.array(req.cloud)
        cloud[5, 1] = np.nan
        req = req.model_copy(update={"cloud": cloud.astype(np.float32)})
    elif case == "target":
        req = req.model_copy(update={"target_id": "nope"})
    elif case == "model":
        objs[0] = objs[0].model_copy(update={"model_id": "sphere"})
        req = req.model_copy(update={"objects": objs})
    r = plan_path(req, cfg, cat)
    assert not r.ok and r.reason
    expect = {"place": "unreachable", "sub_target_limits": "outside the joint limits", "nan_cloud": "not finite",
              "target": "not among the objects", "model": "unknown model"}[case]
    assert expect in r.reason and r.rejections[0].stage == "input"


def test_the_approach_keeps_the_target_as_an_obstacle_for_all_but_the_fingers(cat, cfg):
    from services.path.scene import approach_checker

    obj = PathObject(object_id="cyl", model_id=CYLINDER,
                     T_base_object=Pose.from_matrix(make_T(rot_y(math.pi / 2), np.array([0.5, 0.0, 0.25]))))
    req = scenario_request([obj], "cyl", cat)
    world = build_world(np.asarray(req.cloud), req.objects, "cyl", cat, cfg)
    chk = approach_checker(world, 0.09, cfg)
    T = req.grasps[0].T_base_tcp.to_matrix()
    q_ok = ik_branches(T, Q_WAIT)[0][1]
    assert not chk.check(q_ok).collides  # fingers around the target: fine
    T[2, 3] -= 0.04  # 4 cm too deep: the palm reaches into the cylinder
    res = chk.check(ik_branches(T, Q_WAIT)[0][1])
    assert any(h.part == "palm" and h.other == "cyl" for h in res.hits)
    assert not any(h.part.startswith("finger") and h.other == "cyl" for h in res.hits)


def test_the_next_ranked_grasp_is_used_when_the_first_has_no_plan(cat, cfg):
    objs = paper_objects()
    good = top_grasp(objs[2])
    far = good.model_copy(update={"T_base_tcp": Pose(position_m=(1.5, 0.0, 0.1), quat_wxyz=(0, 1, 0, 0))})
    req = scenario_request(objs, "cyl_top", cat, grasps=[far, good])
    r = plan_path(req, cfg, cat)
    assert r.ok and r.grasp_index == 1
    assert any(j.grasp_index == 0 and j.stage == "ik" for j in r.rejections)


def test_an_empty_cloud_plans_against_the_fitted_objects_alone(cat, cfg):
    req = scenario_request(paper_objects(), "cyl_top", cat)
    r = plan_path(req.model_copy(update={"cloud": np.zeros((0, 3), np.float32)}), cfg, cat)
    assert r.ok, r.reason


def test_when_every_paper_route_is_blocked_the_fallback_plans_it_and_says_so(cat):
    from services.path.scenarios import route_blockers

    cfg = PathConfig()
    base = scenario_request(paper_objects(), "cyl_top", cat)
    blob = route_blockers(base, cfg, np.random.default_rng(3), every_route=True)
    assert blob is not None
    req = scenario_request(paper_objects(), "cyl_top", cat, extra_points=blob, allow_fallback=False)
    r = plan_path(req, cfg, cat)
    assert not r.ok and "no free route" in r.reason
    r = plan_path(req.model_copy(update={"allow_fallback": True}), cfg, cat)
    if not r.ok:  # time-bounded sampling on a shared machine: the bound, not success, is the promise
        assert r.timings.fallback_s <= cfg.fallback_plan_s + 0.3 and "fallback" in r.reason
        return
    assert r.planner == "ompl" and r.segments[0].planner == "ompl"
    assert 0 < r.timings.fallback_s <= cfg.fallback_plan_s + 0.3
    assert r.segments[0].blocked and r.segments[0].blocked[0].startswith("direct:")


@pytest.mark.parametrize("above_mm,ok", [(12.0, True), (30.0, False)])
def test_target_points_are_those_within_the_margin_of_its_fit(cat, cfg, above_mm, ok):
    """A patch of points 12 mm above the target (within 5 sigma of the range noise) is the target's own; a
    patch 30 mm above it is an obstacle in the lift's way (a patch, not one point: an isolated point is an
    outlier to the hand's checks, ``common.collision.hand_cloud``)."""
    objs = paper_objects()
    req = scenario_request(objs, "cyl_top", cat)
    top = objs[2].T_base_object.to_matrix()[:3, 3] + np.array([0.0, 0.0, 0.03 + above_mm / 1000])
    patch = top + np.array([[dx, dy, 0.0] for dx in (-0.002, 0.0, 0.002) for dy in (-0.002, 0.0, 0.002)])
    cloud = np.vstack([np.asarray(req.cloud), patch]).astype(np.float32)
    r = plan_path(req.model_copy(update={"cloud": cloud}), cfg, cat)
    assert r.ok == ok, r.reason
    if not ok:
        assert any(j.stage in ("lift", "approach") and "cloud" in j.reason for j in r.rejections)


def test_auto_lift_tilts_out_from_under_a_neighbour_resting_over_the_targets_end(cat):
    # a pillar along x; a cylinder lies across its far end, 15 mm above it (as one leaning on the pile would):
    # lifting along the axis or straight up brings the held pillar's end into it, up and toward the robot not
    pillar = PathObject(object_id="p", model_id="pillar_s40_l150",
                        T_base_object=Pose.from_matrix(make_T(rot_y(math.pi / 2), np.array([0.54, 0.0, 0.02]))))
    over = PathObject(object_id="c", model_id=CYLINDER, T_base_object=Pose.from_matrix(
        make_T(rot_x(math.pi / 2), np.array([0.62, 0.0, 0.085]))))
    g = top_grasp(pillar)
    T = g.T_base_tcp.to_matrix()
    T[2, 3] = 0.035  # fingertips 15 mm above the table
    req = scenario_request([pillar, over], "p", cat, allow_fallback=False,
                           grasps=[g.model_copy(update={"T_base_tcp": Pose.from_matrix(T)})])
    for mode in ("axis", "vertical", "retreat_vertical"):
        r = plan_path(req, PathConfig(lift_mode=mode), cat)
        assert not r.ok and any("held:p hits c" in j.reason for j in r.rejections if j.stage == "lift"), mode
    r = plan_path(req, PathConfig(), cat)
    assert r.ok, r.reason
    from common.kinematics import tcp_poses

    lift = next(s for s in r.segments if s.name == "lift")
    d = tcp_poses(np.array(lift.q_end_rad))[:3, 3] - tcp_poses(np.array(lift.q_start_rad))[:3, 3]
    assert d[2] > 0.05 and d[0] < -0.05  # up and toward the robot, out from under the cylinder
