"""The path checker: robot parts against the table, the cloud octree, exact obstacles, itself; named hits."""

from __future__ import annotations

import numpy as np
import pytest

from common.collision.environment import cloud_item, obstacle_items
from common.collision.octree import build_octree
from common.collision.primitives import Obstacle
from common.kinematics import dh_flange_poses
from common.robot import Q_WAIT
from common.se3 import make_T
from services.path.checker import SceneChecker, check_order, describe, sphere_cover
from services.path.robot_parts import link_poses, part_poses, robot_parts
from services.path.segments import densify


def test_link_poses_match_the_dh_chain():
    Q = np.random.default_rng(0).uniform(-3, 3, (7, 6))
    np.testing.assert_allclose(link_poses(Q)[:, 7], dh_flange_poses(Q), atol=1e-12)


@pytest.mark.parametrize("kind,size", [("capsule", (0.05, 0.2)), ("box", (0.03, 0.068, 0.03)),
                                       ("cylinder", (0.03, 0.075))])
def test_sphere_covers_hold_the_primitive(kind, size):
    c, r = sphere_cover(kind, size)
    rng = np.random.default_rng(1)
    if kind == "box":
        p = rng.uniform(-1, 1, (4000, 3)) * np.asarray(size)
    else:
        a = rng.uniform(0, 2 * np.pi, 4000)
        rad = size[0] * np.sqrt(rng.uniform(0, 1, 4000))
        p = np.c_[rad * np.cos(a), rad * np.sin(a), rng.uniform(-size[1], size[1], 4000)]
    d = np.linalg.norm(p[:, None] - c[None], axis=-1)
    assert ((d <= r[None]).any(axis=1)).all()


def test_waiting_posture_is_free_and_the_table_is_found():
    chk = SceneChecker(robot_parts(0.09), [])
    assert not chk.check(Q_WAIT).collides
    q = Q_WAIT.copy()
    q[1] = 0.6  # shoulder lift down: the arm goes through the table
    res = chk.check(q)
    assert res.collides and all(h.other == "table" for h in res.hits if h.kind == "table")


def test_cloud_and_obstacle_hits_are_named():
    T = part_poses(Q_WAIT[None], robot_parts(0.09))[0]
    names = [p.name for p in robot_parts(0.09)]
    palm = T[names.index("palm"), :3, 3]
    pts = palm + np.random.default_rng(2).uniform(-0.01, 0.01, (50, 3))
    cloud = cloud_item(build_octree(pts, 0.005), pts)
    chk = SceneChecker(robot_parts(0.09), [cloud])
    res = chk.check(Q_WAIT)
    assert res.collides and any(h.part == "palm" and h.other == "cloud" for h in res.hits)
    box = obstacle_items([Obstacle("block", "box", (0.02, 0.02, 0.02), make_T(t=palm))])
    res = SceneChecker(robot_parts(0.09), box).check(Q_WAIT)
    assert "palm hits block" in describe(res)
    far = obstacle_items([Obstacle("far", "box", (0.02, 0.02, 0.02), make_T(t=palm + np.array([0.0, 0.0, 0.3])))])
    assert not SceneChecker(robot_parts(0.09), far).check(Q_WAIT).collides


def test_check_many_finds_a_blocked_stretch_and_counts_checks():
    q1 = Q_WAIT.copy()
    q1[0] += 1.0
    Q = densify(Q_WAIT, q1, 0.03, 0.01)
    mid = part_poses(Q[len(Q) // 2][None], robot_parts(0.09))[0]
    names = [p.name for p in robot_parts(0.09)]
    box = obstacle_items([Obstacle("post", "box", (0.02, 0.02, 0.02),
                                   make_T(t=mid[names.index("palm"), :3, 3]))])
    chk = SceneChecker(robot_parts(0.09), box)
    res = chk.check_many(Q)
    assert res.collides and res.n_checked < len(Q) and res.result.hits[0].other == "post"
    free = SceneChecker(robot_parts(0.09), []).check_many(Q)
    assert not free.collides and free.n_checked == len(Q)


def test_check_order_is_a_coarse_to_fine_permutation():
    o = check_order(37)
    assert sorted(o.tolist()) == list(range(37)) and o[0] == 0 and o[1] == 16


def test_agrees_with_the_common_robot_checker_near_the_pile():
    """Same answer as ``common.collision.robot_check.RobotChecker`` (fully open hand, no table margin) on
    configurations reaching into the paper's pile: cloud, fitted objects, table, self."""
    from common.collision.primitives import obstacle_from_model
    from common.collision.robot_check import RobotChecker
    from common.ik import ik_tcp
    from common.robot import GRIPPER
    from common.se3 import rot_x, rot_z
    from services.path.inputs import default_catalogue
    from services.path.scenarios import paper_objects, scene_cloud

    cat = default_catalogue(None)
    objs = paper_objects()
    pts = scene_cloud(objs, cat).astype(float)
    pts = pts[pts[:, 2] > 0.005]
    obst = [obstacle_from_model(cat.get(o.model_id), o.T_base_object.to_matrix(), o.object_id) for o in objs]
    ref = RobotChecker(pts, obst, table_z_m=0.0)
    env = [cloud_item(build_octree(pts, 0.005), pts), *obstacle_items(obst)]
    mine = SceneChecker(robot_parts(GRIPPER.max_opening), env, 0.0, 0.0)
    rng = np.random.default_rng(3)
    Q = []
    for _ in range(300):
        R = rot_z(rng.uniform(-np.pi, np.pi)) @ rot_x(np.pi + rng.uniform(-0.8, 0.8))
        p = np.array([rng.uniform(0.35, 0.7), rng.uniform(-0.25, 0.25), rng.uniform(0.0, 0.35)])
        sol = ik_tcp(make_T(R, p)[None])
        Q += [sol.q[0, b] for b in np.flatnonzero(sol.valid[0])[:2]]
    Q = np.array(Q)
    a = np.array([mine.check_many(q[None]).collides for q in Q])
    b = ref.collides_batch(Q)
    assert 0.2 < a.mean() < 0.8  # a mix of free and colliding
    np.testing.assert_array_equal(a, b)


def test_the_fallbacks_c_predicate_agrees_with_the_checker():
    """``SceneChecker.predicate()`` (pinocchio, for OMPL) gives the same answers as ``check_many`` on the
    same world, held object included (fingers fully open, where the self pairs are the same)."""
    from common.ik import ik_tcp
    from common.robot import GRIPPER
    from common.se3 import rot_x, rot_z
    from services.path.config import PathConfig
    from services.path.inputs import default_catalogue, ik_branches
    from services.path.scenarios import paper_objects, scenario_request
    from services.path.scene import build_world, held_checker, transit_checker

    cat, cfg = default_catalogue(None), PathConfig()
    req = scenario_request(paper_objects(), "cyl_top", cat)
    world = build_world(np.asarray(req.cloud), req.objects, "cyl_top", cat, cfg)
    q_grasp = ik_branches(req.grasps[0].T_base_tcp.to_matrix(), Q_WAIT)[0][1]
    rng = np.random.default_rng(5)
    Q = []
    for _ in range(150):
        R = rot_z(rng.uniform(-np.pi, np.pi)) @ rot_x(np.pi + rng.uniform(-0.9, 0.9))
        p = np.array([rng.uniform(0.3, 0.75), rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.45)])
        sol = ik_tcp(make_T(R, p)[None])
        Q += [sol.q[0, b] for b in np.flatnonzero(sol.valid[0])[:3]]
    for chk in (transit_checker(world, GRIPPER.max_opening, cfg),
                held_checker(world, q_grasp, GRIPPER.max_opening, cfg, width_m=GRIPPER.max_opening)):
        fast = chk.predicate()
        a = np.array([chk.check_many(q[None]).collides for q in Q])
        b = np.array([fast(q) for q in Q])
        assert 0.2 < a.mean() < 0.9
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("floor_z", [None, 0.0, -0.2])
def test_the_near_grid_never_misses_a_box_within_reach(floor_z):
    from services.path.nearfield import NearGrid

    rng = np.random.default_rng(7)
    obstacles = [Obstacle(f"b{i}", "box", tuple(rng.uniform(0.01, 0.08, 3)), make_T(t=rng.uniform(-0.4, 0.4, 3)))
                 for i in range(6)]
    obstacles += [Obstacle("low", "box", (0.05, 0.05, 0.01), make_T(t=(0.1, 0.1, 0.01)))]  # on the floor
    items = obstacle_items(obstacles)
    grid = NearGrid(items, floor_z_m=floor_z)
    c = rng.uniform(-0.9, 0.9, (20000, 3))
    r = rng.uniform(0.0, 0.35, 20000)
    lo, hi = np.array([e.lo for e in items]), np.array([e.hi for e in items])
    d = np.linalg.norm(np.maximum(lo[None] - c[:, None], 0) + np.maximum(c[:, None] - hi[None], 0), axis=-1)
    touching = (d <= r[:, None]).any(axis=1)
    near = grid.near(c, r)
    assert touching.any() and not (touching & ~near).any()
    assert near.mean() < 0.9  # and it does cull


@pytest.mark.parametrize("floor_z", [None, 0.0, -0.2])
def test_the_near_grid_with_static_items_never_misses_a_box_within_reach(floor_z):
    """Static items (cached grid, merged on one lattice) and the request's own: still conservative for all,
    and the static grid is built once."""
    from services.path import nearfield
    from services.path.nearfield import NearGrid

    rng = np.random.default_rng(8)
    mine = [Obstacle(f"b{i}", "box", tuple(rng.uniform(0.01, 0.08, 3)), make_T(t=rng.uniform(-0.3, 0.3, 3)))
            for i in range(5)] + [Obstacle("low", "box", (0.05, 0.05, 0.01), make_T(t=(0.1, 0.1, 0.01)))]
    walls = [Obstacle(f"w{i}", "box", (0.01, 0.12, 0.04), make_T(t=(0.1 + 0.25 * i, -0.6, 0.04 + 0.1 * i)))
             for i in range(2)]
    items, static = obstacle_items(mine), obstacle_items(walls)
    grid = NearGrid(items, floor_z_m=floor_z, static=static)
    cached = nearfield._static_grid(static, grid.cell, grid.reach, floor_z)
    assert NearGrid(items, floor_z_m=floor_z, static=static)._clear.shape == grid._clear.shape
    assert nearfield._static_grid(static, grid.cell, grid.reach, floor_z) is cached
    every = items + static
    c = rng.uniform(-0.9, 0.9, (20000, 3))
    r = rng.uniform(0.0, 0.35, 20000)
    lo, hi = np.array([e.lo for e in every]), np.array([e.hi for e in every])
    d = np.linalg.norm(np.maximum(lo[None] - c[:, None], 0) + np.maximum(c[:, None] - hi[None], 0), axis=-1)
    touching = (d <= r[:, None]).any(axis=1)
    near = grid.near(c, r)
    assert touching.any() and not (touching & ~near).any()
    assert near.mean() < 0.9


def test_the_coarse_pass_never_hides_a_collision_between_its_samples():
    """A small cloud blob touched by the hand at one sample only, between the first chunk's samples: the
    leg is still found blocked, at the first colliding sample of the check order (as a sample-by-sample
    scan finds it), for legs of every length around the chunking (32) and two-pass (64) thresholds."""
    parts = robot_parts(0.09)
    names = [p.name for p in parts]
    rng = np.random.default_rng(11)
    for n_turn in (0.3, 0.5, 1.0, 1.9, 2.5):
        q1 = Q_WAIT.copy()
        q1[0] += n_turn
        Q = densify(Q_WAIT, q1, 0.03, 0.01)
        order = check_order(len(Q))
        k = int(order[-1])  # the last sample of the check order: never in the first chunk
        palm = part_poses(Q[k][None], parts)[0, names.index("palm"), :3, 3]
        pts = palm + rng.uniform(-0.004, 0.004, (30, 3))
        chk = SceneChecker(parts, [cloud_item(build_octree(pts, 0.005), pts)])
        single = np.array([chk.check(q).collides for q in Q])
        assert single[k]
        res = chk.check_many(Q)
        assert res.collides and single[res.index]
        if len(Q) <= 64:  # one pass: the first colliding sample of the check order
            assert res.index == int(order[np.argmax(single[order])])
            assert res.n_checked == int(np.argmax(single[order])) + 1


def test_a_lazy_octree_is_built_only_when_needed_and_answers_alike():
    from common.collision.environment import LazyOctree

    T = part_poses(Q_WAIT[None], robot_parts(0.09))[0]
    names = [p.name for p in robot_parts(0.09)]
    pts = T[names.index("palm"), :3, 3] + np.random.default_rng(3).uniform(-0.01, 0.01, (50, 3))
    lazy = LazyOctree(pts, 0.005)
    chk = SceneChecker(robot_parts(0.09), [cloud_item(lazy, pts)])
    far = Q_WAIT.copy()
    far[0] += 2.0  # the arm turned away: the broad phase clears it
    assert not chk.check(far).collides and lazy._tree is None
    eager = SceneChecker(robot_parts(0.09), [cloud_item(build_octree(pts, 0.005), pts)])
    assert chk.check(Q_WAIT) == eager.check(Q_WAIT) and chk.check(Q_WAIT).collides
    assert lazy._tree is not None


def test_the_broad_phase_passes_every_cloud_contact_to_the_exact_test():
    """Configurations grazing two clouds (the cloud and a second, finer one, as the hand's): the hits of
    ``check`` are exactly those of coal on every (part, cloud) pair with no broad phase at all."""
    import coal

    parts = robot_parts(0.08)
    rng = np.random.default_rng(5)
    Q = Q_WAIT + rng.normal(0.0, 0.6, (400, 6))
    T = part_poses(Q, parts)
    moving = [i for i, p in enumerate(parts) if p.link >= 4]
    pick = rng.choice(moving, 12)  # points around random moving parts of random configurations
    centres = T[rng.integers(0, len(Q), 12), pick, :3, 3] + rng.normal(0.0, 0.05, (12, 3))
    pts = (centres[:, None] + rng.normal(0.0, 0.015, (12, 40, 3))).reshape(-1, 3)
    a, b = pts[: len(pts) // 2], pts[len(pts) // 2:]
    env = [cloud_item(build_octree(a, 0.005), a), cloud_item(build_octree(b, 0.002), b)._replace(name="fine")]
    chk = SceneChecker(parts, env, table_z_m=-10.0, self_collision=False)
    req = coal.CollisionRequest()
    n_hits = 0
    for i, q in enumerate(Q):
        want = set()
        for p, part in enumerate(parts):
            tf = coal.Transform3s(T[i, p, :3, :3], T[i, p, :3, 3])
            for e in env:
                if coal.collide(part.geom, tf, e.geom, e.tf, req, coal.CollisionResult()):
                    want.add((part.name, e.name))
        got = {(h.part, h.other) for h in chk.check(q).hits}
        assert got == want, i
        n_hits += bool(want)
    assert 40 < n_hits < 360  # a mix of free and grazing configurations


def test_a_thin_long_piece_beside_the_arm_gets_a_cover_of_its_own_length():
    """A held plate's piece 127 mm long and 2 mm across needs more spheres than the arm's parts: the broad
    phase pads every part to the longest cover (it crashed on the first pick of such a part)."""
    import itertools

    from scipy.spatial import ConvexHull

    from common.parts import ConvexPiece
    from services.path.broadphase import part_arrays

    arm = robot_parts(0.09)
    corners = np.array(list(itertools.product((-0.001, 0.001), (-0.001, 0.001), (-0.0635, 0.0635))))
    piece = ConvexPiece.from_hull(corners, ConvexHull(corners).simplices)
    plate = arm[0]._replace(name="held:plate", kind="convex", size=(0.001, 0.001, 0.0635), piece=piece)
    pa = part_arrays([*arm, plate])
    _, r = sphere_cover("convex", plate.size)
    assert len(r) > 12 and pa.s_local.shape[:2] == pa.s_r.shape == (len(arm) + 1, len(r))
    np.testing.assert_allclose(pa.s_r[-1], r)
