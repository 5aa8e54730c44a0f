"""Convex pieces as collision geometry: clean hulls, grown and shrunk pieces, the distance bound and the exact
distance, coal / fcl geometry, and a mesh part as one obstacle a piece (an L-angle is not its box)."""

from __future__ import annotations

import coal
import fcl
import numpy as np
import pytest
from mesh_parts import l_angle_regions, make_catalogue

from common.collision.convex import (
    centred_piece,
    coal_convex,
    distance,
    distance_bound,
    fcl_convex,
    grown_piece,
    hull_piece,
)
from common.collision.environment import obstacle_items
from common.collision.primitives import obstacle_from_model, obstacles_from_model, points_in_primitive
from common.errors import GeometryError
from common.parts import CylinderModel
from common.se3 import make_T, rot_x, rot_z

_RNG = np.random.default_rng(7)
# a tilted box 40 x 10 x 6 mm and a random blob: pieces with right-angled and with acute corners
BOX = hull_piece((_RNG.choice([-1.0, 1.0], (64, 3)) * [0.02, 0.005, 0.003]) @ (rot_z(0.4) @ rot_x(0.3)).T)
BLOB = hull_piece(_RNG.normal(0.0, 0.01, (40, 3)))


@pytest.fixture(scope="module")
def l_angle(tmp_path_factory):
    return make_catalogue(tmp_path_factory.mktemp("parts")).get("l_angle")


def _exact(piece, points):
    """The reference distance: coal's GJK between the piece and a point (a tiny sphere)."""
    g, dot = coal_convex(piece), coal.Sphere(1e-9)
    out = []
    for p in points:
        res = coal.DistanceResult()
        coal.distance(g, coal.Transform3s(), dot, coal.Transform3s(np.eye(3), p), coal.DistanceRequest(), res)
        out.append(max(res.min_distance, 0.0))
    return np.array(out)


def test_a_hull_has_unique_vertices_outward_faces_and_holds_its_points():
    pts = _RNG.normal(0.0, 0.01, (200, 3))
    h = hull_piece(np.vstack([pts, pts[:10]]))  # duplicates are merged
    assert len(h.vertices) == len(np.unique(h.vertices, axis=0)) < 200
    a, b, c = (h.vertices[h.faces[:, i]] for i in range(3))
    assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() > 0  # outward: positive volume
    assert (h.signed_distance_bound(pts) <= 1e-12).all()
    with pytest.raises(GeometryError, match="flat or degenerate"):
        hull_piece(np.c_[_RNG.normal(size=(20, 2)), np.zeros(20)])


@pytest.mark.parametrize("piece", [BOX, BLOB], ids=["box", "blob"])
def test_a_grown_piece_holds_the_minkowski_sum_and_stays_close(piece):
    m = 0.003
    g = grown_piece(piece, m)
    assert grown_piece(piece, m) is g  # cached
    d = _RNG.normal(size=(2000, 3))
    surf = piece.vertices[_RNG.integers(0, len(piece.vertices), 2000)] + m * d / np.linalg.norm(d, axis=1)[:, None]
    assert (g.signed_distance_bound(surf) <= 1e-9).all()  # every point within m of the piece is inside
    # and no corner sticks out far: the 26 caps keep every grown vertex within sqrt(2) m of the piece
    assert distance(grown_piece(piece, 0.0), g.vertices).max() <= np.sqrt(2) * m + 1e-6


def test_a_shrunk_piece_is_the_piece_pulled_in_but_never_thinner_than_the_floor():
    s = 0.001
    small = grown_piece(BOX, -s)
    assert (-BOX.signed_distance_bound(small.vertices) >= s - 1e-9).all()  # s inside every face
    assert (-BOX.signed_distance_bound(small.vertices)).min() < s + 1e-6  # exactly s from some
    thin = grown_piece(BOX, -0.004)  # 6 mm thick: shrunk by 2 mm only, to an inscribed ball of 1 mm
    ext = np.ptp(thin.vertices @ (rot_z(0.4) @ rot_x(0.3)), axis=0)
    assert np.allclose(ext, [0.036, 0.006, 0.002], atol=1e-6)


@pytest.mark.parametrize("piece", [BOX, BLOB], ids=["box", "blob"])
def test_the_bound_never_exceeds_the_distance_which_is_exact(piece):
    q = _RNG.normal(0.0, 0.02, (300, 3))
    exact = _exact(piece, q)
    assert np.allclose(distance(piece, q), exact, atol=2e-6)
    bound = distance_bound(piece, q)
    assert (bound <= exact + 1e-6).all()  # (GJK tolerance)
    assert np.array_equal(bound == 0, exact == 0)  # inside: both 0
    assert (bound < exact - 1e-4).any()  # near an edge or a corner the bound is short


@pytest.mark.parametrize("piece", [BOX, BLOB], ids=["box", "blob"])
def test_coal_and_fcl_convex_collide_as_the_exact_distance_says(piece):
    q = _RNG.normal(0.0, 0.02, (300, 3))
    d = distance(piece, q)
    r = 0.004
    clear = np.abs(d - r) > 1e-5
    cg, fg = coal_convex(piece), fcl.CollisionObject(fcl_convex(piece), fcl.Transform())
    hit_coal, hit_fcl = [], []
    for p in q:
        hit_coal.append(coal.collide(cg, coal.Transform3s(), coal.Sphere(r), coal.Transform3s(np.eye(3), p),
                                     coal.CollisionRequest(), coal.CollisionResult()) > 0)
        ball = fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(np.eye(3), p))
        hit_fcl.append(fcl.collide(fg, ball, fcl.CollisionRequest(), fcl.CollisionResult()) > 0)
    assert np.array_equal(np.array(hit_coal)[clear], (d <= r)[clear])
    assert np.array_equal(np.array(hit_fcl)[clear], (d <= r)[clear])


def test_a_centred_piece_sits_on_its_box():
    c = centred_piece(BLOB)
    assert np.allclose(c.piece.vertices.min(axis=0), -c.half) and np.allclose(c.piece.vertices.max(axis=0), c.half)
    q = _RNG.normal(0.0, 0.02, (50, 3))
    assert np.allclose(c.piece.signed_distance_bound(q - c.centre), BLOB.signed_distance_bound(q))


def test_a_mesh_part_is_one_obstacle_a_piece_named_by_the_object_and_not_its_box(l_angle):
    T = make_T(rot_z(0.7) @ rot_x(0.2), np.array([0.5, 0.1, 0.05]))
    obs = obstacles_from_model(l_angle, T, "obj7", 0.0)
    assert len(obs) == len(l_angle.convex_pieces) >= 2
    assert {o.name for o in obs} == {"obj7"} and {o.kind for o in obs} == {"convex"}
    free, solid = (p @ T[:3, :3].T + T[:3, 3] for p in l_angle_regions(l_angle))
    inside = np.zeros((2, 20), dtype=bool)
    for o in obs:
        for i, p in enumerate((free, solid)):
            inside[i] |= points_in_primitive(p, o.kind, o.size, o.T_base_obstacle, 0.003, o.piece)
    assert not inside[0].any() and inside[1].all()
    with pytest.raises(GeometryError, match="obstacles_from_model"):
        obstacle_from_model(l_angle, T, "obj7")
    cyl = obstacles_from_model(CylinderModel(0.03, 0.15), T, "c", 0.002)
    assert cyl == [obstacle_from_model(CylinderModel(0.03, 0.15), T, "c", 0.002)]


def test_a_convex_item_has_the_exact_box_of_its_piece_and_is_cached(l_angle):
    T = make_T(rot_z(0.3), np.array([0.4, 0.0, 0.1]))
    obs = obstacles_from_model(l_angle, T, "l", 0.002)
    items = obstacle_items(obs)
    for o, it in zip(obs, items, strict=True):
        v = o.piece.vertices @ o.T_base_obstacle[:3, :3].T + o.T_base_obstacle[:3, 3]
        assert np.allclose(it.lo, v.min(axis=0)) and np.allclose(it.hi, v.max(axis=0))
        assert it.name == "l"
    assert all(a is b for a, b in zip(obstacle_items(obs), items, strict=True))


def test_the_exact_hand_and_robot_checks_take_convex_pieces(l_angle):
    """The closed hand swept down onto a point inside a leg: free above, hit on the way (fcl's continuous
    check) and at the end, by the object's name; the whole robot (coal) there too."""
    from common.collision import RobotChecker, hand_model, hand_vs_obstacles, swept_hand_vs_obstacles
    from common.kinematics import tcp_pose
    from common.robot import Q_WAIT
    from common.se3 import rot_y
    from sim.scripted import tcp_ik

    T1 = tcp_pose(Q_WAIT)
    T1[2, 3] -= 0.25
    _, solid = l_angle_regions(l_angle)
    T_obj = make_T(rot_y(0.3), T1[:3, 3] - rot_y(0.3) @ solid[0])  # the leg's point at the TCP
    obs = obstacles_from_model(l_angle, T_obj, "l1", 0.0)
    hand = hand_model(0.0)
    T0 = T1.copy()
    T0[2, 3] += 0.2
    assert not hand_vs_obstacles(T0, obs, hand).collides
    end = hand_vs_obstacles(T1, obs, hand)
    assert end.collides and {h.other for h in end.hits} == {"l1"}
    swept = swept_hand_vs_obstacles(T0, T1, obs, hand)
    assert swept.collides and {h.other for h in swept.hits} == {"l1"}
    assert 0.0 < swept.hits[0].time < 1.0
    # the robot carries its hand open: the leg's point at the palm's centre (95 mm up Z_E from the TCP)
    palm = T1[:3, 3] - 0.095 * T1[:3, 2]
    obs = obstacles_from_model(l_angle, make_T(rot_y(0.3), palm - rot_y(0.3) @ solid[0]), "l1", 0.0)
    checker = RobotChecker(None, obs, table_z_m=None, self_collision=False)
    res = checker.check(tcp_ik(T1, Q_WAIT))
    assert res.collides and ("palm", "l1") in {(h.part, h.other) for h in res.hits}
    assert not checker.check(tcp_ik(T0, Q_WAIT)).collides


def test_the_culls_distances_to_convex_pieces_are_lower_bounds_and_tight_within_reach(l_angle):
    from common.collision.hand_cloud import distances_to_primitives

    T = make_T(rot_z(0.2) @ rot_x(1.1), np.array([0.5, 0.0, 0.05]))
    obs = obstacles_from_model(l_angle, T, "l1", 0.003)
    p = T[:3, 3] + _RNG.uniform(-0.12, 0.12, (3000, 3))
    d = distances_to_primitives([o.kind for o in obs], [o.size for o in obs],
                                np.array([o.T_base_obstacle for o in obs]), p, [o.piece for o in obs], 0.03)
    for o, row in zip(obs, d, strict=True):
        local = (p - o.T_base_obstacle[:3, 3]) @ o.T_base_obstacle[:3, :3]
        exact = distance(o.piece, local)
        assert (row <= exact + 1e-9).all()  # never more than the distance: a cull drops nothing it could touch
        assert np.array_equal(row == 0, exact == 0)  # inside: 0, and only there
        near = exact <= 0.02  # within reach: the larger of the planes' bound and the box's distance
        box = np.linalg.norm(np.maximum(np.abs(local[near]) - np.asarray(o.size), 0.0), axis=1)
        assert np.allclose(row[near], np.maximum(distance_bound(o.piece, local[near]), box))
        assert (row[~near] > 0.0).all()
