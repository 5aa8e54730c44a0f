"""Pieces of the grasp search: arm capsule frames, the cloud filters and octree, the fcl obstacle cull,
swept hand volumes, tie groups, grip widths, IK reach."""

from __future__ import annotations

import numpy as np
import pytest

from common.collision.hand_check import count_hand_points, hand_model
from common.collision.primitives import shape_T
from common.kinematics import pin_model, tcp_poses
from common.messages.sim import BoxSpec
from common.parts import Catalogue
from common.robot import ARM_SHAPES, GRIPPER, Q_WAIT
from services.grasp.arm import arm_shape_poses, arm_shapes, check_arm
from services.grasp.candidates import grip_geometry
from services.grasp.checks import hand_at, swept_hand, table_clearance
from services.grasp.cloud import CloudChecker, crop, remove_sparse, voxel_octree
from services.grasp.config import HandConfig
from services.grasp.obstacles import FIRST_HIT_NONE, build_obstacles, first_hits, hand_shapes
from services.grasp.rank import distance_bins
from services.grasp.reach import OK, UNREACHABLE, reach
from services.grasp.scenes import BENCH_MODELS, lying

CAT = Catalogue.from_specs(BENCH_MODELS)


def test_arm_capsule_frames_match_pinocchio():
    import pinocchio as pin

    shapes, links, T_link, _ = arm_shapes(0.0)
    q = Q_WAIT + np.array([0.3, -0.2, 0.4, 0.1, -0.5, 0.7])
    P = arm_shape_poses(q[None], links, T_link)[0]
    m = pin_model()
    d = m.createData()
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacements(m, d)
    for k, name in enumerate(shapes.names):
        s = next(x for x in ARM_SHAPES if x.name == name)
        assert np.allclose(d.oMf[m.getFrameId(s.link)].homogeneous @ shape_T(s), P[k], atol=1e-12)


def test_arm_check_finds_table_walls_and_cloud():
    obstacles = build_obstacles([], None, 0.0, 0.0)
    bad, _ = check_arm(Q_WAIT[None], None, obstacles, 0.0, 0.005)
    assert not bad[0]
    low = Q_WAIT.copy()
    low[1] = 0.3  # shoulder turned down: the upper arm goes through the table
    bad, what = check_arm(low[None], None, obstacles, 0.0, 0.005)
    assert bad[0] and "table" in what[0]
    # a cloud blob on the forearm at the waiting posture
    _, links, T_link, _ = arm_shapes(0.0)
    P = arm_shape_poses(Q_WAIT[None], links, T_link)[0]
    blob = P[3, :3, 3] + np.random.default_rng(0).normal(0, 0.005, (50, 3))
    bad, what = check_arm(Q_WAIT[None], voxel_octree(blob, 0.01), obstacles, -1.0, 0.005)
    assert bad[0] and "cloud" in what[0]


def test_remove_sparse_drops_isolated_points_only():
    rng = np.random.default_rng(1)
    g = np.linspace(0, 0.1, 51)
    A, B = np.meshgrid(g, g)
    plane = np.column_stack([A.ravel(), B.ravel(), np.zeros(A.size)])
    lone = rng.uniform(0.3, 0.6, (20, 3))
    keep = remove_sparse(np.vstack([plane, lone]), 0.008, 4)
    assert keep[: len(plane)].all() and not keep[len(plane):].any()
    assert remove_sparse(np.vstack([plane, [[50.0, 50.0, 50.0]]]), 0.008, 4).sum() == len(plane)  # sparse grid


def test_crop_is_a_box_test():
    p = np.random.default_rng(2).uniform(-1, 1, (1000, 3)).astype(np.float32)
    lo, hi = np.array([-0.5, -0.2, 0.0]), np.array([0.5, 0.3, 0.9])
    expect = p[((p >= lo) & (p <= hi)).all(axis=1)]
    assert np.array_equal(crop(p, lo, hi), expect.astype(float))


def test_octree_decisions_are_conservative_and_exact_counts_match():
    rng = np.random.default_rng(3)
    pts = rng.uniform([0.45, -0.1, 0.0], [0.65, 0.1, 0.2], (3000, 3))
    hand = hand_model(0.08, True, 0.002)
    T = tcp_poses(Q_WAIT + rng.normal(0, 0.05, (40, 6)))
    T[:, :3, 3] = rng.uniform([0.5, -0.05, 0.05], [0.6, 0.05, 0.15], (40, 3))
    ch = CloudChecker(pts, 0.002)
    exact = count_hand_points(T, pts, hand).counts.sum(axis=1) > 0
    hits = ch.hits(T, hand)
    assert not (exact & ~hits.bad).any()  # no missed collision
    assert np.array_equal(ch.exact_counts(T, hand), count_hand_points(T, pts, hand).counts)
    vo = voxel_octree(pts, 0.002)
    assert vo.n_points <= len(pts)


def test_swept_hand_is_the_box_union_along_the_approach():
    hand = hand_at(0.08, True, 0.0)
    sw = swept_hand(hand, 0.1)
    lo0, hi0 = hand.centres - hand.halves, hand.centres + hand.halves
    lo1, hi1 = sw.centres - sw.halves, sw.centres + sw.halves
    assert np.allclose(hi1, hi0) and np.allclose(lo1[:, 2], lo0[:, 2] - 0.1)
    assert np.allclose(lo1[:, :2], lo0[:, :2]) and np.allclose(sw.between_half, hand.between_half)
    T = np.eye(4)[None].copy()
    T[0, :3, :3] = np.diag([1.0, -1.0, -1.0])  # pointing down
    T[0, 2, 3] = 0.03
    z, _ = table_clearance(T, hand)
    assert np.isclose(z[0], 0.03 - 0.02)  # fingertips TCP_DEPTH_M below the TCP


@pytest.mark.parametrize("turned", [False, True])
def test_obstacle_cull_and_certain_hits_give_fcl_first_hit(turned):
    # the sphere cull (certain misses) and the inner balls (certain hits) answer as fcl alone would: the
    # same first (shape, obstacle) pair for every pose
    import fcl

    from common.se3 import quat_wxyz_to_matrix

    model = CAT.get("cylinder")
    others = [("nb", model, lying(0.54, 0.07, 0.03)), ("nb2", CAT.get("square_pillar"), lying(0.5, -0.08, 0.02))]
    box = BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.3, 0.3), wall_height_m=0.1)
    obs = build_obstacles(others, box, 0.0, 0.0)
    assert obs.names == ("nb", "nb2", "wall_+x", "wall_-x", "wall_+y", "wall_-y")
    shapes, centres = hand_shapes(swept_hand(hand_at(0.08, True, 0.0), 0.08), with_between=True)
    rng = np.random.default_rng(4)
    n = 300
    T = np.repeat(np.eye(4)[None], n, axis=0)
    T[:, :3, 3] = rng.uniform([0.3, -0.25, 0.03], [0.8, 0.25, 0.4], (n, 3))
    if turned:
        qs = rng.normal(size=(n, 4))
        T[:, :3, :3] = [quat_wxyz_to_matrix(q / np.linalg.norm(q)) for q in qs]
    Ts = np.repeat(T[:, None], len(centres), axis=1)
    Ts[:, :, :3, 3] += np.einsum("nij,kj->nki", T[:, :3, :3], centres)
    ob, sh = first_hits(Ts, shapes, obs)
    brute = []
    for i in range(n):
        first = (FIRST_HIT_NONE, FIRST_HIT_NONE)
        for k, g in enumerate(shapes.geoms):
            a = fcl.CollisionObject(g, fcl.Transform(Ts[i, k, :3, :3], Ts[i, k, :3, 3]))
            m = next((m for m, o in enumerate(obs.objects)
                      if fcl.collide(a, o, fcl.CollisionRequest(), fcl.CollisionResult())), None)
            if m is not None:
                first = (m, k)
                break
        brute.append(first)
    assert 0.2 * n < sum(b[0] != FIRST_HIT_NONE for b in brute) < 0.9 * n  # both kinds well represented
    assert list(zip(ob.tolist(), sh.tolist(), strict=True)) == brute


def test_tie_groups_have_no_fixed_edges():
    d = np.array([0.4800001, 0.4799999, 0.4849, 0.4851, 0.49])
    g = distance_bins(d, 0.005)
    assert g[0] == g[1] == g[2] and g[3] == g[4] == g[0] + 1


def test_grip_width_and_too_wide():
    cfg = HandConfig()  # default: 'fit'
    T = np.repeat(np.eye(4)[None], 2, axis=0)
    T[1, :3, :3] = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Y_E along the object axis z
    grip = grip_geometry(CAT.get("cylinder"), np.eye(4), T, cfg)
    assert np.isclose(grip.width[0], 0.06) and np.isclose(grip.opening[0], 0.08)
    assert grip.too_wide[1] and grip.opening[1] == GRIPPER.max_opening
    pillar = grip_geometry(CAT.get("square_pillar"), np.eye(4), T[:1], cfg)
    assert np.isclose(pillar.width[0], 0.04)
    full = grip_geometry(CAT.get("cylinder"), np.eye(4), T, HandConfig(opening="max"))  # fully open
    assert np.allclose(full.opening, GRIPPER.max_opening) and np.array_equal(full.too_wide, grip.too_wide)


def test_reach_same_branch_pre_grasp_and_unreachable():
    T = tcp_poses(Q_WAIT)[None]
    T_pre = T.copy()
    T_pre[0, :3, 3] -= 0.08 * T[0, :3, 2]
    r = reach(T, T_pre, 1.0)
    assert r.status[0] == OK
    b = r.order[0, 0]
    assert np.isclose(r.phi[0, b], 0.0, atol=1e-6)
    assert np.allclose(tcp_poses(r.q_pre[0, b]), T_pre[0], atol=1e-6)
    far = T.copy()
    far[0, :3, 3] = [2.0, 0.0, 0.3]
    assert reach(far, far, 1.0).status[0] == UNREACHABLE


def test_arm_check_includes_self_collision():
    obstacles = build_obstacles([], None, 0.0, 0.0)
    folded = Q_WAIT.copy()
    folded[2] = 2.9  # elbow folded: the forearm comes down onto the shoulder
    bad, what = check_arm(folded[None], None, obstacles, -10.0, 0.0)
    assert bad[0] and what[0].startswith("self:")


def test_all_pairs_counts_match_the_shared_exact_count():
    from services.grasp.cloud import all_pairs_counts

    rng = np.random.default_rng(5)
    pts = rng.uniform([0.45, -0.1, 0.0], [0.65, 0.1, 0.2], (300, 3))
    hand = hand_model(0.06, True, 0.002)
    T = tcp_poses(Q_WAIT + rng.normal(0, 0.05, (300, 6)))
    T[:, :3, 3] = rng.uniform([0.5, -0.05, 0.05], [0.6, 0.05, 0.15], (300, 3))
    counts = all_pairs_counts(T, pts, hand, chunk=64)
    assert np.array_equal(counts, count_hand_points(T, pts, hand).counts) and counts.sum() > 0
    ch = CloudChecker(pts, 0.002)
    assert ch.exact and np.array_equal(ch.hits(T, hand).bad, counts.sum(axis=1) > 0)


@pytest.mark.parametrize("model_id", ["cylinder", "square_pillar"])
def test_target_distance_keeps_target_points(model_id):
    # the points it leaves at +inf are beyond the margin; the rest have target_points' distances
    from common.collision.hand_check import target_points
    from services.grasp.cloud import target_distance

    model = CAT.get(model_id)
    T = lying(0.54, 0.02, 0.03)
    rng = np.random.default_rng(3)
    pts = T[:3, 3] + rng.uniform(-0.15, 0.15, (5000, 3))
    d = target_distance(pts, model, T, 0.005)
    assert np.array_equal(d <= 0.005, target_points(pts, model, T, 0.005))
    assert np.isinf(d).any() and np.isfinite(d).sum() > 100
