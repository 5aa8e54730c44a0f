"""Collision world: hand interference model, whole robot, exact and swept primitive checks."""

from __future__ import annotations

import numpy as np
import pytest

from common.collision import (
    HandCloudChecker,
    Obstacle,
    RobotChecker,
    bin_walls,
    build_octree,
    count_hand_points,
    hand_model,
    hand_vs_obstacles,
    obstacle_from_model,
    straight_poses,
    swept_hand_vs_obstacles,
    target_points,
)
from common.errors import GeometryError, InvalidPose
from common.kinematics import tcp_pose
from common.parts import load_catalogue
from common.robot import GRIPPER, Q_WAIT
from common.se3 import make_T, rot_x

DOWN = np.diag([1.0, -1.0, -1.0])  # hand frame: Z_E down, X_E = base x, Y_E = -base y


def _hand_pose(x=0.5, y=0.0, z=0.1):
    return make_T(DOWN, np.array([x, y, z]))


def _block(centre, half, step=0.002):
    axes = [np.arange(c - h, c + h + 1e-9, step) for c, h in zip(centre, half, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _pile():
    cyl = load_catalogue().get("cylinder_r30_l150")
    p, _ = cyl.sample_surface(0.004)
    # the paper's pile: two cylinders lying along y, a third along x across them
    Ts = [make_T(rot_x(np.pi / 2), np.array([0.505, 0.0, 0.03])),
          make_T(rot_x(np.pi / 2), np.array([0.575, 0.0, 0.03])),
          make_T(np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]]), np.array([0.54, 0.0, 0.0787]))]
    return cyl, Ts, np.vstack([p @ T[:3, :3].T + T[:3, 3] for T in Ts])


def test_finger_cutting_a_block_is_found_and_named():
    T = _hand_pose()
    y_finger = -(GRIPPER.max_opening / 2 + GRIPPER.finger_thickness / 2)  # left finger (+Y_E) at base -y
    cloud = _block((0.5, y_finger, 0.1 - 0.01), (0.006, 0.012, 0.006))
    exact = count_hand_points(T, cloud)
    counts = dict(zip(exact.parts, exact.counts[0], strict=True))
    assert counts["finger_left"] > 0 and counts["finger_right"] == 0 and counts["palm"] == 0
    checker = HandCloudChecker(cloud)
    assert checker.collides(T).tolist() == [True]
    res = checker.check(T)
    assert res.collides and [h.part for h in res.hits] == ["finger_left"]
    assert res.hits[0].other == "cloud" and res.hits[0].points == counts["finger_left"]


def test_points_between_the_fingers_are_ignored():
    T = _hand_pose()
    cloud = _block((0.5, 0.0, 0.1), (0.03, 0.03, 0.03))  # a 60 mm block between open fingers
    assert not count_hand_points(T, cloud).collides[0]
    checker = HandCloudChecker(cloud)
    assert not checker.collides(T)[0]
    assert not checker.check(T).collides


def test_target_points_left_out():
    cyl, Ts, cloud = _pile()
    T = make_T(np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]), Ts[2][:3, 3])  # X_E along the top axis
    open_hand = hand_model()
    assert not count_hand_points(T, cloud, open_hand).collides[0]  # the target lies between the fingers
    closed = hand_model(0.05)  # fingers closed into the target's surface
    assert count_hand_points(T, cloud, closed).collides[0]
    ignore = target_points(cloud, cyl, Ts[2])
    assert 0 < ignore.sum() < len(cloud) / 2
    assert not count_hand_points(T, cloud, closed, ignore).collides[0]
    assert not HandCloudChecker(cloud, ignore, closed).check(T).collides
    T_low = T.copy()
    T_low[2, 3] -= 0.03  # fingertips now in the lower cylinders
    res = HandCloudChecker(cloud, ignore).check(T_low)
    assert res.collides and {h.part for h in res.hits} <= {"finger_left", "finger_right"}


def test_octree_check_is_conservative():
    _, _, cloud = _pile()
    rng = np.random.default_rng(0)
    T = np.tile(_hand_pose(0.54, 0.0, 0.09), (300, 1, 1))
    T[:, :3, 3] += rng.uniform(-0.05, 0.05, (300, 3))
    exact = count_hand_points(T, cloud)
    checker = HandCloudChecker(cloud)
    octree = checker.collides(T)
    assert not (exact.collides & ~octree).any()
    assert (octree != exact.collides).mean() < 0.1
    assert (checker.exact(T).counts == exact.counts).all()


def test_swept_check_finds_collision_half_way():
    wall = Obstacle("block", "box", (0.02, 0.1, 0.02), make_T(t=np.array([0.5, 0.0, 0.03])))
    T0, T1 = _hand_pose(0.3, 0.0, 0.05), _hand_pose(0.7, 0.0, 0.05)
    assert not hand_vs_obstacles(T0, [wall]).collides
    assert not hand_vs_obstacles(T1, [wall]).collides
    res = swept_hand_vs_obstacles(T0, T1, [wall])
    assert res.collides and res.hits[0].other == "block"
    assert 0.3 < res.hits[0].time < 0.7
    mid = straight_poses(T0, T1, 0.01)
    assert len(mid) == 41 and hand_vs_obstacles(mid[20], [wall]).collides


def test_fitted_objects_and_bin_walls_are_named():
    cyl = load_catalogue().get("cylinder_r30_l150")
    ob = obstacle_from_model(cyl, make_T(rot_x(np.pi / 2), np.array([0.5, 0.0, 0.03])), "object_2")
    res = hand_vs_obstacles(_hand_pose(0.5, 0.06, 0.05), [ob])
    assert res.collides and {h.other for h in res.hits} == {"object_2"}
    walls = bin_walls((0.5, 0.0, 0.0), 0.3, 0.3, 0.12)
    res = hand_vs_obstacles(_hand_pose(0.66, 0.0, 0.1), walls)
    assert res.collides and {h.other for h in res.hits} == {"wall_+x"}
    assert not hand_vs_obstacles(_hand_pose(0.5, 0.0, 0.1), walls).collides


def test_robot_free_at_waiting_posture_and_names_hits():
    _, _, cloud = _pile()
    rc = RobotChecker(cloud)
    assert not rc.collides(Q_WAIT) and not rc.check(Q_WAIT).collides
    res = rc.check(np.zeros(6))  # arm stretched along +x, flange level: hand on the table
    assert res.collides and any(h.kind == "table" for h in res.hits)
    block = _block(tcp_pose(Q_WAIT)[:3, 3] + np.array([0, 0, 0.1]), (0.01, 0.01, 0.01))  # in the palm
    res = RobotChecker(block, table_z_m=None).check(Q_WAIT)
    assert res.collides and all(h.other == "cloud" and h.points > 0 for h in res.hits)
    Q = np.random.default_rng(1).uniform(-np.pi, np.pi, (50, 6))
    assert rc.collides_batch(Q).tolist() == [rc.collides(q) for q in Q]


def test_robot_obstacles_and_self_collision():
    wall = Obstacle("wall_+x", "box", (0.01, 0.3, 0.2), make_T(t=tcp_pose(Q_WAIT)[:3, 3]))
    res = RobotChecker(obstacles=[wall]).check(Q_WAIT)
    assert res.collides and {h.other for h in res.hits} == {"wall_+x"}
    folded = np.array([0.0, -1.0, 3.1, 0.0, 0.0, 0.0])  # forearm folded onto the upper arm
    res = RobotChecker(table_z_m=None).check(folded)
    assert res.collides and all(h.kind == "self" for h in res.hits)


def test_bad_inputs_raise():
    with pytest.raises(GeometryError, match=r"cloud\[1\]"):
        build_octree(np.array([[0, 0, 0], [np.nan, 0, 0]]))
    with pytest.raises(GeometryError, match="resolution_m"):
        build_octree(np.zeros((3, 3)), 0.0)
    with pytest.raises(InvalidPose):
        count_hand_points(np.full((4, 4), np.nan), np.zeros((3, 3)))
    with pytest.raises(GeometryError, match="opening_m"):
        hand_model(0.2)


def test_swept_robot_finds_collision_between_free_ends():
    from common.collision.swept_robot import robot_vs_obstacles, swept_robot_vs_obstacles
    from common.ik import ik_tcp
    from common.phi_s import select_min_phi_s

    Ts = np.tile(_hand_pose(), (21, 1, 1))
    Ts[:, 0, 3] = np.linspace(0.35, 0.65, 21)
    Ts[:, 2, 3] = 0.2
    sel = select_min_phi_s(ik_tcp(Ts))
    assert sel.ok.all()
    block = [Obstacle("object_1", "box", (0.01, 0.1, 0.01), make_T(t=np.array([0.5, 0.0, 0.19])))]
    assert not robot_vs_obstacles(sel.q[0], block).collides
    assert not robot_vs_obstacles(sel.q[-1], block).collides
    res = swept_robot_vs_obstacles(sel.q, block)
    assert res.collides and res.hits[0].other == "object_1" and 0.3 < res.hits[0].time < 0.7


@pytest.mark.parametrize("self_collision", [True, False])
def test_robot_broad_phase_agrees_with_pairwise(self_collision):
    _, _, cloud = _pile()
    rc = RobotChecker(cloud, self_collision=self_collision)
    Q = np.random.default_rng(2).uniform(-np.pi, np.pi, (200, 6))
    single = [rc.collides(q) for q in Q]
    assert rc.collides_batch(Q).tolist() == single
    assert [rc.check(q).collides for q in Q] == single


def test_degenerate_obstacle_named():
    from common.parts import DegenerateSizeError

    bad = Obstacle("wall_+x", "box", (0.01, 0.0, 0.1), np.eye(4))
    with pytest.raises(DegenerateSizeError, match=r"box size\[1\]"):
        hand_vs_obstacles(_hand_pose(), [bad])
    with pytest.raises(GeometryError, match="sphere"):
        RobotChecker(obstacles=[Obstacle("x", "sphere", (0.1,), np.eye(4))])


def test_the_swept_check_holds_with_open3d_and_pinocchio_loaded():
    """fcl's continuous check missed this collision once open3d or pinocchio was loaded (every service loads one):
    a translation is checked by its swept hulls instead."""
    import open3d  # noqa: F401
    import pinocchio  # noqa: F401

    wall = Obstacle("block", "box", (0.02, 0.1, 0.02), make_T(t=np.array([0.5, 0.0, 0.03])))
    res = swept_hand_vs_obstacles(_hand_pose(0.3, 0.0, 0.05), _hand_pose(0.7, 0.0, 0.05), [wall])
    assert res.collides and {h.other for h in res.hits} == {"block"}
    assert res.hits[0].time == pytest.approx(0.425, abs=0.01)
