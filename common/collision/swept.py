"""Exact primitive checks with python-fcl: the hand against fitted object models and bin walls, static and
swept (continuous) along a straight approach.

The hand parts are the boxes of ``common.collision.hand_check.hand_model`` in the ``tcp`` frame; obstacles
are ``Obstacle``s in ``base``. The swept check moves the hand from ``T_start`` to ``T_end`` (both
T_base_tcp) and reports the first contact of each part with its time as a fraction [0, 1] of the motion: a
translation exactly (each box's swept hull, bisected), a rotation with fcl's linear continuous motion.
"""

from __future__ import annotations

import numpy as np

from common.collision.hand_check import HandModel, hand_model
from common.collision.primitives import Obstacle, fcl_geometry
from common.collision.results import CheckResult, Collision
from common.ik import validate_poses

__all__ = ["hand_vs_obstacles", "straight_poses", "swept_hand_vs_obstacles"]


def _fcl_tf(T: np.ndarray):
    import fcl

    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _one(T: np.ndarray, name: str) -> np.ndarray:
    T = validate_poses(T, name)
    if len(T) != 1:
        from common.errors import GeometryError

        raise GeometryError(f"{name} must be one pose, got {len(T)}")
    return T[0]


def _part_T(T_base_tcp: np.ndarray, centre: np.ndarray) -> np.ndarray:
    out = T_base_tcp.copy()
    out[:3, 3] = T_base_tcp[:3, 3] + T_base_tcp[:3, :3] @ centre
    return out


def _objects(hand: HandModel, obstacles: list[Obstacle] | tuple[Obstacle, ...]):
    import fcl

    parts = [fcl.CollisionObject(fcl_geometry("box", tuple(h))) for h in hand.halves]
    obs = [fcl.CollisionObject(fcl_geometry(o.kind, o.size, o.piece), _fcl_tf(o.T_base_obstacle)) for o in obstacles]
    return parts, obs


def hand_vs_obstacles(T_base_tcp: np.ndarray, obstacles: list[Obstacle] | tuple[Obstacle, ...],
                      hand: HandModel | None = None) -> CheckResult:
    """Static exact check of the hand at one pose against ``obstacles``; names part and obstacle."""
    import fcl

    hand = hand or hand_model()
    T = _one(T_base_tcp, "T_base_tcp")
    parts, obs = _objects(hand, obstacles)
    hits = []
    for name, centre, po in zip(hand.names, hand.centres, parts, strict=True):
        po.setTransform(_fcl_tf(_part_T(T, centre)))
        for o, oo in zip(obstacles, obs, strict=True):
            if fcl.collide(po, oo, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.append(Collision(name, o.name, "obstacle"))
    return CheckResult.of(hits)


def swept_hand_vs_obstacles(T_start: np.ndarray, T_end: np.ndarray,
                            obstacles: list[Obstacle] | tuple[Obstacle, ...],
                            hand: HandModel | None = None) -> CheckResult:
    """Continuous check of the hand moving from ``T_start`` to ``T_end`` (T_base_tcp) against ``obstacles``:
    each colliding (part, obstacle) pair with its time of first contact in [0, 1]."""
    import fcl

    hand = hand or hand_model()
    T0, T1 = _one(T_start, "T_start"), _one(T_end, "T_end")
    if np.allclose(T0[:3, :3], T1[:3, :3], atol=1e-9):
        return _swept_translation(T0, T1, obstacles, hand)
    parts, obs = _objects(hand, obstacles)
    hits = []
    for name, centre, po in zip(hand.names, hand.centres, parts, strict=True):
        tf0, tf1 = _fcl_tf(_part_T(T0, centre)), _fcl_tf(_part_T(T1, centre))
        for o, oo in zip(obstacles, obs, strict=True):
            po.setTransform(tf0)
            req = fcl.ContinuousCollisionRequest(ccd_motion_type=fcl.CCDMotionType.CCDM_LINEAR)
            res = fcl.ContinuousCollisionResult()
            fcl.continuousCollide(po, tf1, oo, _fcl_tf(o.T_base_obstacle), req, res)
            if res.is_collide:
                hits.append(Collision(name, o.name, "obstacle", 0, float(res.time_of_contact)))
    hits.sort(key=lambda h: h.time)
    return CheckResult.of(hits)


def _swept_translation(T0: np.ndarray, T1: np.ndarray, obstacles, hand: HandModel,
                       iterations: int = 20) -> CheckResult:
    """The swept check of a pure translation, exactly: a box moved along a line sweeps the convex hull of its
    two end positions, checked statically; the first contact by bisection of the line (to 2^-20 of it).
    fcl's continuous check (the rotating case below) misses collisions once open3d or pinocchio is loaded in the
    process (this test's box, found at t = 0.425 alone, missed with open3d imported first). Exact but slower: 8.2 ms
    an obstacle against the continuous check's 0.34 ms (``binpick bench geometry``); no service calls it."""
    import fcl
    from scipy.spatial import ConvexHull


    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    obs = [fcl.CollisionObject(fcl_geometry(o.kind, o.size, o.piece), _fcl_tf(o.T_base_obstacle)) for o in obstacles]
    d = T1[:3, 3] - T0[:3, 3]
    hits = []
    for name, centre, half in zip(hand.names, hand.centres, hand.halves, strict=True):
        start = (_part_T(T0, centre)[:3, :3] @ (corners * np.asarray(half)).T).T + _part_T(T0, centre)[:3, 3]

        def swept(t: float, start: np.ndarray = start):
            pts = np.vstack([start, start + t * d])
            tris = ConvexHull(pts).simplices  # GJK reads the vertices only: the faces' winding does not matter
            faces = np.column_stack([np.full(len(tris), 3), tris]).astype(np.int32).ravel()
            return fcl.CollisionObject(fcl.Convex(pts, len(tris), faces))  # not cached: one per bisection step

        at_start = fcl.CollisionObject(fcl_geometry("box", tuple(half)), _fcl_tf(_part_T(T0, centre)))
        for o, oo in zip(obstacles, obs, strict=True):
            if not fcl.collide(swept(1.0), oo, fcl.CollisionRequest(), fcl.CollisionResult()):
                continue
            lo, hi = 0.0, 1.0
            if not fcl.collide(at_start, oo, fcl.CollisionRequest(), fcl.CollisionResult()):
                for _ in range(iterations):
                    mid = (lo + hi) / 2
                    if fcl.collide(swept(mid), oo, fcl.CollisionRequest(), fcl.CollisionResult()):
                        hi = mid
                    else:
                        lo = mid
            else:
                hi = 0.0
            hits.append(Collision(name, o.name, "obstacle", 0, float(hi)))
    hits.sort(key=lambda h: h.time)
    return CheckResult.of(hits)


def straight_poses(T_start: np.ndarray, T_end: np.ndarray, step_m: float = 0.005) -> np.ndarray:
    """Poses (S, 4, 4) along the straight line from ``T_start`` to ``T_end`` every ``step_m`` [m] or less,
    keeping ``T_start``'s orientation (for sampling an approach against the cloud, which fcl cannot sweep)."""
    T0, T1 = _one(T_start, "T_start"), _one(T_end, "T_end")
    d = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
    n = max(2, int(np.ceil(d / step_m)) + 1)
    s = np.linspace(0.0, 1.0, n)
    out = np.repeat(T0[None], n, axis=0)
    out[:, :3, 3] = T0[:3, 3] + s[:, None] * (T1[:3, 3] - T0[:3, 3])
    return out
