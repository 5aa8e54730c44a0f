"""The shared hand-vs-cloud policy (common.collision.hand_cloud): which points the hand sees, the exact swept
check, and the promise it exists for: a grasp the grasp planner returns has an approach the path planner
accepts."""

from __future__ import annotations

import numpy as np
import pytest

from common.collision.hand_check import count_hand_points
from common.collision.hand_cloud import HandCloudPolicy, hand_at, hand_points, remove_sparse, swept_counts
from common.messages.path import PathGrasp, PathObject
from common.parts import Catalogue
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import BENCH_MODELS, bench_requests, lying, sampled_cloud
from services.path.config import PathConfig
from services.path.scene import build_world, hand_sweep_free
from services.path.sequence import grasp_frames

CAT = Catalogue.from_specs(BENCH_MODELS)


def test_the_sparse_filter_grid_is_fixed_in_base_so_a_crop_agrees_inside():
    rng = np.random.default_rng(0)
    p = np.vstack([rng.uniform(0, 0.2, (3000, 3)), rng.uniform(0, 0.2, (40, 3)) * [1, 1, 0.1] + [0, 0, 0.3]])
    full = remove_sparse(p, 0.008, 4)
    inner = (np.abs(p - 0.1) < 0.05).all(axis=1)
    crop = (np.abs(p - 0.1) < 0.08).all(axis=1)  # more than the 3-voxel neighbourhood beyond ``inner``
    assert np.array_equal(remove_sparse(p[crop], 0.008, 4)[inner[crop]], full[inner])


def test_hand_points_leave_out_the_table_the_target_the_explained_and_the_isolated():
    pol = HandCloudPolicy()
    T_t, T_o = lying(0.5, 0.0, 0.03), lying(0.5, 0.1, 0.03)
    cyl = CAT.get("cylinder")
    cloud = sampled_cloud([("t", "cylinder", T_t), ("o", "cylinder", T_o)], BENCH_MODELS)
    blob = np.array([0.5, -0.1, 0.05]) + np.random.default_rng(1).normal(0, 0.002, (30, 3))
    lone = np.array([[0.4, -0.2, 0.05]])
    table = np.array([[0.45, 0.0, 0.005]])
    ob = next(iter([("cylinder", (0.03, 0.075))]))
    pts = hand_points(np.vstack([cloud, blob, lone, table]), (cyl, T_t), [ob[0]], [ob[1]], T_o[None], 0.0, pol)
    assert len(pts) == len(blob)  # only the unexplained blob is left to the hand's cloud check
    assert np.allclose(np.sort(pts, axis=0), np.sort(blob, axis=0))


def test_the_swept_check_is_exact_along_the_approach():
    pol = HandCloudPolicy()
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # pointing down
    T[:3, 3] = (0.5, 0.0, 0.05)
    p = np.array([[0.5, 0.0, 0.05 + 0.15]])  # 150 mm above the TCP: above the palm (65-125 mm) at the grasp,
    hand = hand_at(0.08, pol.include_lrf, pol.cloud_margin_m)  # in its way on the approach
    assert not count_hand_points(T, p, hand).collides[0]
    counts = swept_counts(T[None], p, 0.08, 0.08, pol)
    assert counts.sum() == 1 and hand.names[int(counts[0].argmax())] == "palm"
    T_on = T.copy()
    T_on[2, 3] += 0.04  # the sampled pose 40 mm back along the approach sees the same point
    assert count_hand_points(T_on, p, hand).collides[0]
    assert swept_counts(T[None], p, 0.08, 0.02, pol).sum() == 0  # a shorter approach does not reach it


@pytest.mark.parametrize("seed", [90000, 90001])
def test_every_returned_grasp_has_an_approach_the_path_planner_accepts(seed, scan_set):
    """Simulated LRF scans of a cluttered bin, its walls' points kept (truth poses as the fitted objects): the
    hand's approach of every grasp the grasp planner returns is free for the path planner's exact check of the
    same policy."""
    gcfg, pcfg = GraspConfig(), PathConfig()
    assert gcfg.hand.cloud_policy() == pcfg.hand_cloud  # the defaults are one policy
    n = 0
    for req in bench_requests(scan_set("clutter", seed, 2, walls="keep"))[:6]:
        rep = plan_grasps(req, gcfg)
        objs = [PathObject(object_id=o.object_id, model_id=o.model_id, T_base_object=o.T_base_object)
                for o in req.objects]
        world = build_world(np.asarray(req.cloud), objs, req.target_id, CAT, pcfg, req.bin)
        for g in rep.grasps:
            pg = PathGrasp(T_base_tcp=g.T_base_hand, approach_dir=g.approach_dir, opening_m=g.opening_m,
                           pregrasp_distance_m=g.pre_grasp_distance_m)
            T, _, a = grasp_frames(pg)
            free, why = hand_sweep_free(world, T, a, pg.opening_m, pg.pregrasp_distance_m, pcfg)
            assert free, (req.target_id, g.candidate, why)
            n += 1
    assert n > 0
