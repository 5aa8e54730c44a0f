"""Exact and swept (continuous) checks of the whole robot against primitives with python-fcl.

The robot's shapes (``common.collision.robot_check.robot_geometry``) are placed by pinocchio FK. Along a
joint path ``Q`` (S, 6), each shape moves between consecutive configurations with fcl's linear motion of its
pose, which approximates the true (joint-space) motion; keep the steps short (a few centimetres at the
TCP, e.g. from ``common.ik`` along a straight approach) for a faithful answer.
"""

from __future__ import annotations

import numpy as np

from common.collision.primitives import Obstacle, fcl_geometry
from common.collision.results import CheckResult, Collision
from common.collision.robot_check import robot_geometry
from common.kinematics import pin_model, validate_q
from common.robot import ARM_SHAPES, HAND_SHAPES

__all__ = ["robot_shape_poses", "robot_vs_obstacles", "swept_robot_vs_obstacles"]


def robot_shape_poses(Q: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """(shape names (G,), poses (S, G, 4, 4) in ``base``) for configurations ``Q`` (S, 6) [rad]."""
    import pinocchio as pin

    Q = validate_q(Q).reshape(-1, 6)
    geo = robot_geometry()
    model = pin_model()
    data, gd = model.createData(), pin.GeometryData(geo.geom_model)
    out = np.zeros((len(Q), len(geo.names), 4, 4))
    for s, q in enumerate(Q):
        pin.updateGeometryPlacements(model, data, geo.geom_model, gd, q)
        for g in range(len(geo.names)):
            out[s, g] = gd.oMg[g].homogeneous
    return geo.names, out


def _fcl_tf(T: np.ndarray):
    import fcl

    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _setup(obstacles):
    import fcl

    shapes = [*ARM_SHAPES, *HAND_SHAPES]
    parts = [fcl.CollisionObject(fcl_geometry(s.kind, s.size)) for s in shapes]
    obs = [fcl.CollisionObject(fcl_geometry(o.kind, o.size, o.piece), _fcl_tf(o.T_base_obstacle)) for o in obstacles]
    return shapes, parts, obs


def robot_vs_obstacles(q: np.ndarray, obstacles: list[Obstacle] | tuple[Obstacle, ...]) -> CheckResult:
    """Static exact check of configuration ``q`` (6,) against ``obstacles`` (the base is not checked)."""
    import fcl

    names, poses = robot_shape_poses(q)
    shapes, parts, obs = _setup(obstacles)
    hits = []
    for g, (s, po) in enumerate(zip(shapes, parts, strict=True)):
        if s.link == "base_link":
            continue
        po.setTransform(_fcl_tf(poses[0, g]))
        for o, oo in zip(obstacles, obs, strict=True):
            if fcl.collide(po, oo, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.append(Collision(names[g], o.name, "obstacle"))
    return CheckResult.of(hits)


def swept_robot_vs_obstacles(Q: np.ndarray, obstacles: list[Obstacle] | tuple[Obstacle, ...]) -> CheckResult:
    """Continuous check along the joint path ``Q`` (S >= 2, 6): for each (shape, obstacle) pair, its first
    contact, ``time`` being the fraction [0, 1] of the whole path."""
    import fcl

    names, poses = robot_shape_poses(Q)
    S = len(poses)
    shapes, parts, obs = _setup(obstacles)
    hits = []
    for g, (s, po) in enumerate(zip(shapes, parts, strict=True)):
        if s.link == "base_link":
            continue
        for o, oo in zip(obstacles, obs, strict=True):
            tf_o = _fcl_tf(o.T_base_obstacle)
            for k in range(max(1, S - 1)):
                po.setTransform(_fcl_tf(poses[k, g]))
                end = _fcl_tf(poses[min(k + 1, S - 1), g])
                req = fcl.ContinuousCollisionRequest(ccd_motion_type=fcl.CCDMotionType.CCDM_LINEAR)
                res = fcl.ContinuousCollisionResult()
                fcl.continuousCollide(po, end, oo, tf_o, req, res)
                if res.is_collide:
                    t = (k + float(res.time_of_contact)) / max(1, S - 1)
                    hits.append(Collision(names[g], o.name, "obstacle", 0, t))
                    break
    hits.sort(key=lambda h: h.time)
    return CheckResult.of(hits)
