"""The grasp service's exact checks against a mesh part: an L-angle is its two legs (convex pieces), not its
bounding box, for the hand vs the other objects and vs the target, and for the cloud points it explains."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from mesh_parts import L_THICKNESS_M, l_angle_regions, lying_on_leg, make_catalogue

from common.collision.hand_cloud import explained
from common.se3 import make_T, rot_x, rot_z
from services.grasp.hand_obstacles import PASSES, hand_obstacle_hits
from services.grasp.obstacles import FIRST_HIT_NONE, RobotShapes, build_obstacles, first_hits, sphere_cover


@pytest.fixture(scope="module")
def l_angle(tmp_path_factory):
    return make_catalogue(tmp_path_factory.mktemp("parts")).get("l_angle")


def _probe(half_m: float) -> RobotShapes:
    """A small box (a stand-in for a hand part) with the sphere cover the grasp checks use."""
    h = np.full((1, 3), half_m)
    off, sub_r, inner = sphere_cover(h)
    return RobotShapes(("probe",), (fcl.Box(*(2 * h[0])),), np.linalg.norm(h, axis=1), off, sub_r, inner)


def test_a_box_in_the_concavity_is_free_and_one_in_a_leg_hits_the_object(l_angle):
    T = make_T(rot_z(0.5) @ rot_x(0.4), np.array([0.5, 0.05, 0.1]))
    obs = build_obstacles([("l1", l_angle, T)], None, 0.0, 0.003)
    assert set(obs.names) == {"l1"} and len(obs.names) == len(l_angle.convex_pieces)
    free, solid = l_angle_regions(l_angle)  # within the L's bounding box: its old stand-in would hit all
    assert (np.abs(free) <= np.asarray(l_angle.half_extents_m)).all()
    shapes = _probe(0.003)  # a 6 mm cube: 5.2 mm to its corners, the points 9 mm clear, grown by 3 mm
    for pts, want_hit in ((free, False), (solid, True)):
        Ts = np.tile(np.eye(4), (len(pts), 1, 1, 1))
        Ts[:, 0, :3, :3] = T[:3, :3]
        Ts[:, 0, :3, 3] = pts @ T[:3, :3].T + T[:3, 3]
        ob, _ = first_hits(Ts, shapes, obs)
        assert ((ob != FIRST_HIT_NONE) == want_hit).all()
        assert all(obs.names[o] == "l1" for o in ob[ob >= 0])


def test_the_fingers_reach_into_the_concavity_to_grip_a_leg(l_angle):
    """The L lying on one leg, the other upright: a top-down grasp across the upright leg at a 60 mm opening
    puts one finger over the lying leg, inside the L's bounding box. Against the L's pieces the hand and its
    swept approach are free; 22 mm lower the fingertips go into the lying leg: the target is hit."""
    T = lying_on_leg(l_angle, (0.5, 0.0, 0.0))
    b_out = float((l_angle.vertices @ np.array([-1.0, -1.0, 0.0]) / np.sqrt(2)).max())
    y_leg = T[1, 3] + b_out - L_THICKNESS_M / 2  # the upright leg's mid-plane
    G = make_T(np.column_stack([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
               np.array([T[0, 3], y_leg, 0.030]))  # fingertips 20 mm below the TCP: 5 mm over the lying leg
    others = build_obstacles([], None, 0.0, 0.003)
    target = build_obstacles([("l1", l_angle, T)], None, 0.0, 0.003)
    hits = hand_obstacle_hits(G[None], np.array([0.06]), others, target, True, 0.1)
    assert hits.check[0] == FIRST_HIT_NONE, hits
    low = G.copy()
    low[2, 3] -= 0.022
    hits = hand_obstacle_hits(low[None], np.array([0.06]), others, target, True, 0.1)
    check = int(hits.check[0])
    assert check >= 0 and PASSES[check][1] and target.names[hits.obstacle[0]] == "l1"
    assert hits.shape[0].startswith("finger")


def test_points_on_the_legs_are_explained_and_points_in_the_concavity_are_not(l_angle):
    T = make_T(rot_z(1.0), np.array([0.4, -0.1, 0.05]))
    bare = build_obstacles([("l1", l_angle, T)], None, 0.0, 0.0)
    surf, _ = l_angle.sample_surface(0.004, 0)
    free, _ = l_angle_regions(l_angle, clear_m=0.007)
    pts = np.vstack([surf, free]) @ T[:3, :3].T + T[:3, 3]
    mask = explained(pts, bare.kinds, bare.sizes, bare.T_base, 0.006, bare.pieces)
    # CoACD's pieces follow the surface to within a few tenths of a millimetre (its concavity threshold)
    assert mask[:len(surf)].mean() > 0.999
    assert not mask[len(surf):].any()
