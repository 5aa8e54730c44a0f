"""The arm (not the hand) at a configuration: its capsules against the cloud (coal octree), the table, the
other fitted objects and the bin walls (python-fcl), and the robot against itself.

Environment checks use the arm's shapes only (``common.robot.ARM_SHAPES`` on the link frames of
``common.robot_chain``: link i is DH frame i-1 turned by q_i about its z): the hand is checked by the
grasp search itself at its real finger opening, while ``common.collision.robot_check.RobotChecker``
carries the hand fully open (it would reject grasps whose narrower opening clears a neighbour). Its
self-collision check (arm links and hand) is used as is. The base and shoulder shapes are fixed to the
table and left out. Octree leaves inflate the cloud by up to one voxel (conservative).
Lengths [m], angles [rad].
"""

from __future__ import annotations

from functools import lru_cache

import coal
import fcl
import numpy as np

from common.collision.octree import CloudOctree
from common.collision.primitives import shape_T
from common.kinematics import dh_joint_transform
from common.robot import ARM_SHAPES, LINK_NAMES, T_BASE_DH0
from services.grasp.obstacles import FIRST_HIT_NONE, ObstacleSet, RobotShapes, first_hits

__all__ = ["arm_shape_poses", "arm_shapes", "check_arm", "self_checker"]

_SKIP = ("base_link_0", "shoulder_link_0")


@lru_cache(maxsize=8)
def arm_shapes(margin_m: float) -> tuple[RobotShapes, tuple[int, ...], np.ndarray, tuple]:
    """The checked arm capsules grown by ``margin_m``: fcl shapes, link index of each (1..6), their
    frames in the link (K, 4, 4), and the coal capsules."""
    shapes = [s for s in ARM_SHAPES if s.name not in _SKIP]
    links = tuple(LINK_NAMES.index(s.link) + 1 for s in shapes)
    T_link = np.array([shape_T(s) for s in shapes])
    r = [s.size[0] + margin_m for s in shapes]
    h = [s.size[1] for s in shapes]
    geoms = tuple(fcl.Capsule(ri, 2 * hi) for ri, hi in zip(r, h, strict=True))
    coal_geoms = tuple(coal.Capsule(ri, 2 * hi) for ri, hi in zip(r, h, strict=True))
    radii = np.array([ri + hi for ri, hi in zip(r, h, strict=True)])
    n = 6  # a tighter cover for the cull: n spheres along each capsule's segment
    t = (np.arange(n) + 0.5) / n * 2 - 1  # in (-1, 1)
    offsets = np.zeros((len(shapes), n, 3))
    offsets[:, :, 2] = np.outer(h, t)
    sub_r = np.array(r) + np.array(h) / n
    return (RobotShapes(tuple(s.name for s in shapes), geoms, radii, offsets, sub_r, np.array(r)), links, T_link,
            coal_geoms)


@lru_cache(maxsize=1)
def self_checker():
    """The shared whole-robot checker with no environment: self-collision only (built once, ~70 ms)."""
    from common.collision.robot_check import RobotChecker

    return RobotChecker(cloud=None, obstacles=(), table_z_m=None, self_collision=True)


def arm_shape_poses(q: np.ndarray, links: tuple[int, ...], T_link: np.ndarray) -> np.ndarray:
    """T_base_shape (N, K, 4, 4) of the capsules at configurations ``q`` (N, 6) [rad]."""
    n = len(q)
    frames = []
    T = np.broadcast_to(T_BASE_DH0, (n, 4, 4))
    for i in range(6):
        c, s = np.cos(q[:, i]), np.sin(q[:, i])
        Rz = np.zeros((n, 4, 4))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1] = c, -s, s, c
        Rz[:, 2, 2] = Rz[:, 3, 3] = 1.0
        frames.append(T @ Rz)  # link i+1 = DH frame i turned by q_i about its z
        T = T @ dh_joint_transform(q[:, i], i)
    L = np.stack(frames, axis=1)  # (N, 6, 4, 4): links 1..6
    idx = np.asarray(links) - 1
    return L[:, idx] @ T_link[None]


def check_arm(q: np.ndarray, octree: CloudOctree | None, obstacles: ObstacleSet, table_z_m: float,
              margin_m: float) -> tuple[np.ndarray, list[str]]:
    """Collision of the arm at configurations ``q`` (N, 6): (collides (N,), description per config)."""
    shapes, links, T_link, coal_geoms = arm_shapes(float(margin_m))
    q = np.asarray(q, dtype=float)
    P = arm_shape_poses(q, links, T_link)
    n, K = P.shape[:2]
    bad = np.zeros(n, dtype=bool)
    what = [""] * n
    # table: the lowest point of each capsule (its axis is the shape's z)
    half = np.array([g.halfLength for g in coal_geoms])
    rad = np.array([g.radius for g in coal_geoms])
    low = P[:, :, 2, 3] - np.abs(P[:, :, 2, 2]) * half - rad
    t_bad = low < table_z_m
    for i in np.flatnonzero(t_bad.any(axis=1)):
        bad[i], what[i] = True, f"{shapes.names[int(np.argmax(t_bad[i]))]} hits table"
    selfc = self_checker()
    for i in np.flatnonzero(selfc.collides_batch(q) & ~bad):
        hit = selfc.check(q[i]).hits
        bad[i], what[i] = True, f"self: {hit[0].part} hits {hit[0].other}" if hit else "self-collision"
    ob, sh = first_hits(P, shapes, obstacles)
    for i in np.flatnonzero((ob != FIRST_HIT_NONE) & ~bad):
        bad[i], what[i] = True, f"{shapes.names[sh[i]]} hits {obstacles.names[ob[i]]}"
    if octree is not None and octree.n_points:
        req = coal.CollisionRequest()
        eye = coal.Transform3s()
        for i in np.flatnonzero(~bad):
            for k in range(K):
                T = P[i, k]
                if coal.collide(coal_geoms[k], coal.Transform3s(T[:3, :3], T[:3, 3]), octree.tree, eye, req,
                                coal.CollisionResult()):
                    bad[i], what[i] = True, f"{shapes.names[k]} hits cloud"
                    break
    return bad, what
