"""A non-prehensile recovery for an object the two-finger grasp cannot take because it lies against a bin wall
(pure geometry, no bus): the closed fingers come down on the object's top, press lightly and drag it
horizontally away from the wall, then rise. A lying cylinder rolls (its centre moves about half the hand's
travel); a lying square pillar, pressed harder at the middle of its top and dragged, tips over its far bottom
edge (a quarter turn: its centre moves one side width). Either way the wall side gets the fingers' room (12 mm
each).

A lying cylinder on the floor hemmed in by a neighbour lying beside it (closer than the fingers need) is
rolled the same way, away from the neighbour, across its own axis.

Only the paper's primitives are nudged: a cylinder rolls and a square pillar tips as computed here; a user
mesh part does neither predictably, so ``plan_nudge`` gives it no plan and ``nudge_move`` refuses it with a
reason (``NUDGED_MODELS``). Neighbours and other objects may be any part: a mesh part is its convex pieces
to the checks (``common.collision.obstacles_from_model``) and its bounding box to the gaps (never larger
than the true gap).

``wall_gaps`` measures the gap between an object (fitted model and pose) and each bin wall,
``neighbour_gaps`` the gap across a lying cylinder's axis to each neighbour beside it; ``plan_nudge`` gives
the TCP poses of the move (hand pointing down, X_E along the object's axis) or None when the object is not a
lying one near a wall (or, given ``neighbours``, near one of them). Joint trajectories are built from these by
the cell (``common.ik``).
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np

from common.messages.limits import joint_motion_problem
from common.messages.sim import BoxSpec
from common.parts import CylinderModel, ObjectModel, SquarePillarModel
from common.robot import TCP_DEPTH_M

__all__ = [
    "NUDGED_MODELS",
    "NudgeMove",
    "NudgePlan",
    "neighbour_gaps",
    "nudge_move",
    "nudgeable",
    "plan_nudge",
    "wall_gaps",
]

NUDGED_MODELS = (CylinderModel, SquarePillarModel)
"""The models a nudge knows how to move: a cylinder rolls, a square pillar tips."""


def nudgeable(model: ObjectModel) -> bool:
    """Whether ``model`` is one a nudge moves predictably (a cylinder or a square pillar)."""
    return isinstance(model, NUDGED_MODELS)

_WALL_NORMALS = {"far": (1.0, 0.0), "near": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}


def _extent(model: ObjectModel, R: np.ndarray, n: np.ndarray) -> float:
    """Half extent [m] of the model (rotation R in the base frame) along the unit direction n."""
    if isinstance(model, CylinderModel):
        c = min(1.0, abs(float(R[:, 2] @ n)))
        return c * model.length_m / 2 + model.radius_m * float(np.sqrt(1.0 - c * c))
    return float(sum(abs(float(R[:, i] @ n)) * h for i, h in enumerate(model.half_extents_m)))


def wall_gaps(model: ObjectModel, T_base_object: np.ndarray, bin_spec: BoxSpec) -> dict[str, float]:
    """Wall name -> gap [m] between the object's outline and the wall's inner face (negative: overlap)."""
    cx, cy = bin_spec.center_xy_m
    hx, hy = bin_spec.inner_size_xy_m[0] / 2, bin_spec.inner_size_xy_m[1] / 2
    faces = {"far": cx + hx, "near": -(cx - hx), "left": cy + hy, "right": -(cy - hy)}
    p, R = T_base_object[:3, 3], T_base_object[:3, :3]
    out = {}
    for wall in bin_spec.walls:
        n = np.array([*_WALL_NORMALS[wall], 0.0])
        out[wall] = faces[wall] - float(p @ n) - _extent(model, R, n)
    return out


def neighbour_gaps(model: ObjectModel, T_base_object: np.ndarray,
                   neighbours: list[tuple[str, ObjectModel, np.ndarray]], min_overlap_m: float = 0.01,
                   ) -> dict[str, tuple[float, np.ndarray]]:
    """For a cylinder: neighbour id -> (gap [m], unit horizontal direction towards it across the cylinder's
    axis) for each neighbour beside it: not above its axis (resting on it), not below its underside, and
    overlapping it by ``min_overlap_m`` along the axis. Empty for other models or an upright cylinder."""
    R, p = T_base_object[:3, :3], T_base_object[:3, 3]
    axis = np.array([R[0, 2], R[1, 2], 0.0])
    if not isinstance(model, CylinderModel) or np.linalg.norm(axis) < 1e-3:
        return {}
    axis /= np.linalg.norm(axis)
    across = np.array([-axis[1], axis[0], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    bottom = p[2] - _extent(model, R, up)
    out = {}
    for oid, m, T in neighbours:
        Rn, pn = T[:3, :3], T[:3, 3]
        if pn[2] - _extent(m, Rn, up) > p[2] or pn[2] + _extent(m, Rn, up) < bottom + min_overlap_m:
            continue  # resting on it, or flat below it: not beside it
        d = pn - p
        if abs(float(d @ axis)) > _extent(model, R, axis) + _extent(m, Rn, axis) - min_overlap_m:
            continue  # beyond its ends
        side = across if float(d @ across) >= 0 else -across
        out[oid] = (abs(float(d @ across)) - _extent(model, R, side) - _extent(m, Rn, side), side)
    return out


class NudgePlan(NamedTuple):
    wall: str  # the wall left ("far", ...) or "neighbour <id>"
    gap_m: float
    away_xy: tuple[float, float]  # unit direction from the wall (neighbour) into the free side
    poses: tuple[np.ndarray, ...]  # T_base_tcp: above, on the top (pressing), dragged, risen
    kind: str  # "roll" (cylinder) or "tip" (pillar)


def _down_pose(p: np.ndarray, x_axis: np.ndarray) -> np.ndarray:
    z = np.array([0.0, 0.0, -1.0])
    x = np.array([x_axis[0], x_axis[1], 0.0])
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    if x[0] < 0:  # keep the wrist turn small: X_E forwards
        x = -x
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = p
    return T


def plan_nudge(model: ObjectModel, T_base_object: np.ndarray, bin_spec: BoxSpec, max_gap_m: float = 0.02,
               target_gap_m: float = 0.035, press_m: float = 0.004, clear_m: float = 0.08,
               max_axis_z: float = 0.35, max_travel_m: float = 0.12, pillar_offset: float = 0.0,
               pillar_press_m: float = 0.008, pillar_extra_m: float = 0.03, table_z_m: float = 0.0,
               max_raised_m: float = 0.01, neighbours: list[tuple[str, ObjectModel, np.ndarray]] | None = None,
               ) -> NudgePlan | None:
    """The TCP poses of a nudge away from the nearest wall, if the object lies (|axis . z| <= ``max_axis_z``)
    within ``max_gap_m`` of it; the drag aims at a gap of ``target_gap_m`` (a rolling cylinder moves half
    the hand's travel; a tipping pillar one side width), capped at ``max_travel_m``. ``press_m`` /
    ``pillar_press_m``: fingertips this far below the top. Only an
    object on the floor (its underside within ``max_raised_m`` of ``table_z_m``) is nudged.

    Given ``neighbours`` ((id, model, T_base_object) of the other detections), a cylinder is rolled away from
    the nearest neighbour beside it instead (``neighbour_gaps``), if the other side is not hemmed in too.
    None for a model a nudge cannot move predictably (not a cylinder or a square pillar: ``nudgeable``)."""
    if not nudgeable(model):
        return None
    R, p = T_base_object[:3, :3], T_base_object[:3, 3]
    if neighbours is None:
        gaps = wall_gaps(model, T_base_object, bin_spec)
        if not gaps:
            return None
        wall = min(gaps, key=gaps.get)
        gap = gaps[wall]
        n = np.array([*_WALL_NORMALS[wall], 0.0])
    else:
        near = {k: v for k, v in neighbour_gaps(model, T_base_object, neighbours).items() if v[0] <= max_gap_m}
        if not near:
            return None
        oid = min(near, key=lambda k: near[k][0])
        gap, n = near[oid]
        if any(float(v[1] @ n) < 0 for v in near.values()):
            return None  # hemmed in on both sides: nowhere to roll
        wall = f"neighbour {oid}"
    if gap > max_gap_m or abs(float(R[2, 2])) > max_axis_z:
        return None
    if p[2] - _extent(model, R, np.array([0.0, 0.0, 1.0])) > table_z_m + max_raised_m:
        return None  # resting on other objects, not on the bin's floor: rolling it would be a gamble
    away = -n
    top = p[2] + _extent(model, R, np.array([0.0, 0.0, 1.0]))
    shift = max(target_gap_m - gap, 0.01)
    if isinstance(model, CylinderModel):
        kind, travel, contact = "roll", 2.0 * shift, p.copy()
    else:  # a pillar: pressed on its top (``pillar_offset`` x half its width towards the wall), it tips over
        kind, travel = "tip", shift + pillar_extra_m
        contact = p + n * pillar_offset * _extent(model, R, n)
        press_m = pillar_press_m
    travel = min(travel, max_travel_m)
    tip_z = top - press_m
    tcp_z = tip_z + TCP_DEPTH_M  # the TCP sits TCP_DEPTH_M up from the fingertips; the hand points down
    on = np.array([contact[0], contact[1], tcp_z])
    poses = (_down_pose(on + np.array([0.0, 0.0, clear_m]), R[:, 2]), _down_pose(on, R[:, 2]),
             _down_pose(on + away * travel, R[:, 2]),
             _down_pose(on + away * travel + np.array([0.0, 0.0, clear_m]), R[:, 2]))
    return NudgePlan(wall, gap, (float(away[0]), float(away[1])), poses, kind)


# --- the joint trajectory and its checks --------------------------------------------------------------------

class NudgeMove(NamedTuple):
    """A checked nudge: ``times_s`` (N,) and ``q_rad`` (N, 6), gripper closed from the start; or ``reason``
    (not empty) why there is none."""

    times_s: np.ndarray
    q_rad: np.ndarray
    reason: str = ""


def ik_near(T: np.ndarray, q_near: np.ndarray) -> np.ndarray | None:
    """The closed-form IK branch nearest ``q_near`` (each joint at its 2 pi turn nearest), or None."""
    from common.ik import ik_tcp
    from common.robot import Q_LOWER, Q_UPPER

    sol = ik_tcp(np.asarray(T, dtype=float))
    q, valid = sol.q[0], sol.valid[0]
    if not valid.any():
        return None
    q = q[valid]
    q = q_near + (q - q_near + np.pi) % (2 * np.pi) - np.pi
    q = q[((q >= Q_LOWER) & (q <= Q_UPPER)).all(axis=1)]
    if not len(q):
        return None
    return q[int(np.argmin(np.abs(q - q_near).sum(axis=1)))]


def _line(T0: np.ndarray, T1: np.ndarray, step_m: float) -> list[np.ndarray]:
    d = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
    n = max(1, int(np.ceil(d / step_m)))
    out = []
    for s in np.linspace(0.0, 1.0, n + 1)[1:]:
        T = T0.copy()
        T[:3, 3] = T0[:3, 3] + s * (T1[:3, 3] - T0[:3, 3])
        out.append(T)
    return out


def nudge_move(plan: NudgePlan, model: ObjectModel, T_base_object: np.ndarray,
               others: list[tuple[str, ObjectModel, np.ndarray]], cloud: np.ndarray, bin_spec: BoxSpec,
               q_start: np.ndarray, q_end: np.ndarray, table_z_m: float = 0.0, joint_speed_rad_s: float = 0.8,
               drag_speed_m_s: float = 0.04, step_m: float = 0.005, margin_m: float = 0.003,
               max_points: int = 5, own_m: float = 0.012) -> NudgeMove:
    """The joint trajectory of ``plan`` from ``q_start`` back to ``q_end`` [rad], checked: the transits with
    the whole robot (open hand) against the cloud (less the target's points), the bin walls and the table; the
    closed hand along the Cartesian part against the cloud, the walls and the other fitted objects; and the
    corridor the object rolls or slides into against the cloud and the other objects. ``others``:
    (id, model, T_base_object) of the other detections (any part: a mesh part is its convex pieces).
    A ``model`` that is not a cylinder or a square pillar is refused (``reason``): the moves are theirs."""
    from common.collision import (
        WALL_NAMES,
        RobotChecker,
        bin_walls,
        count_hand_points,
        hand_model,
        hand_vs_obstacles,
        obstacle_from_model,
        obstacles_from_model,
        points_in_primitive,
        target_points,
    )

    empty = np.zeros((0,)), np.zeros((0, 6))
    if not nudgeable(model):
        return NudgeMove(*empty, f"model '{model.model_id}' is not a cylinder or a square pillar: only those are "
                         "nudged")
    cloud = np.asarray(cloud, dtype=float).reshape(-1, 3)
    # the target's own points, its range noise (3 mm sigma, grazing rays) included
    mine = target_points(cloud, model, T_base_object, margin_m=own_m) if len(cloud) else np.zeros(0, bool)
    rest = cloud[~mine]
    walls = bin_walls((*bin_spec.center_xy_m, 0.0), bin_spec.inner_size_xy_m[0], bin_spec.inner_size_xy_m[1],
                      bin_spec.wall_height_m, bin_spec.wall_thickness_m, table_z_m)
    walls = [w for w in walls if w.name in {WALL_NAMES[side] for side in bin_spec.walls}]  # the bin's own
    obstacles = [ob for oid, m, T in others for ob in obstacles_from_model(m, T, oid, margin_m)]
    # the object's way is checked against the walls too, but the one it leaves
    in_the_way = obstacles + [w for w in walls if w.name != WALL_NAMES.get(plan.wall)]
    # the corridor: the object at its start and shifted on to where it should stop, plus a margin
    away = np.array([*plan.away_xy, 0.0])
    travel = float(np.linalg.norm(plan.poses[2][:3, 3] - plan.poses[1][:3, 3]))
    # a rolling cylinder moves half the hand's travel; a tipping pillar lands one side width further out
    shift = travel / 2 if plan.kind == "roll" else 2 * _extent(model, T_base_object[:3, :3], -away)
    body = obstacle_from_model(model, T_base_object, "target", 0.0)
    for s in np.linspace(0.0, shift + 0.01, 6)[1:]:
        T = T_base_object.copy()
        T[:3, 3] += away * s
        n = int(points_in_primitive(rest, body.kind, body.size, T, margin_m).sum()) if len(rest) else 0
        if n > max_points:
            return NudgeMove(*empty, f"the way is not clear: {n} points {s * 1e3:.0f} mm out")
        moved = body._replace(T_base_obstacle=T)
        hit = [o.name for o in in_the_way if _overlap(moved, o)]
        if hit:
            return NudgeMove(*empty, f"the way is not clear: {hit[0]} {s * 1e3:.0f} mm out")
    # the closed hand along the Cartesian part (above -> on the top -> dragged -> risen)
    hand = hand_model(0.0, include_lrf=True, margin_m=margin_m)
    cart = [plan.poses[0]]
    for a, b in zip(plan.poses[:-1], plan.poses[1:], strict=True):
        cart += _line(a, b, step_m)
    Tc = np.array(cart)
    if len(rest):
        batch = count_hand_points(Tc, rest, hand)
        bad = np.flatnonzero(batch.counts.sum(axis=1) > max_points)
        if len(bad):
            return NudgeMove(*empty, f"the hand would touch the cloud ({batch.result(int(bad[0])).describe()}) "
                             f"at step {int(bad[0])} of {len(Tc)}")
    for i, T in enumerate(Tc):
        hit = hand_vs_obstacles(T, walls + obstacles, hand)
        if hit.collides:
            return NudgeMove(*empty, f"the hand would hit {hit.describe()} at step {i} of {len(Tc)}")
    # joints: IK along the Cartesian part, continuous from q_start
    q = [np.asarray(q_start, dtype=float)]
    for T in cart:
        qn = ik_near(T, q[-1])
        if qn is None or (len(q) > 1 and np.abs(qn - q[-1]).max() > 0.3):
            return NudgeMove(*empty, f"no continuous IK at TCP {np.round(T[:3, 3], 3).tolist()}")
        q.append(qn)
    q.append(np.asarray(q_end, dtype=float))
    Q = np.array(q)
    # the transits (start -> above, risen -> end) with the whole robot
    checker = RobotChecker(rest if len(rest) else None, walls + obstacles, table_z_m)
    for a, b in ((Q[0], Q[1]), (Q[-2], Q[-1])):
        n = max(2, int(np.ceil(np.abs(b - a).max() / 0.02)) + 1)
        path = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        hits = checker.collides_batch(path)
        if hits.any():
            res = checker.check(path[int(np.argmax(hits))])
            return NudgeMove(*empty, f"the arm would hit {res.describe()} on the way")
    # timing: transits at the joint speed, the Cartesian part at the drag speed (slow near the object)
    dt = [max(1.0, float(np.abs(Q[1] - Q[0]).max()) / joint_speed_rad_s)]
    for a, b in itertools.pairwise(Tc):
        dt.append(max(0.05, float(np.linalg.norm(b[:3, 3] - a[:3, 3])) / drag_speed_m_s))
    dt.append(max(1.0, float(np.abs(Q[-1] - Q[-2]).max()) / joint_speed_rad_s))
    times = np.concatenate([[0.0], np.cumsum(dt)])
    # the speeds above ignore accelerations, which the hardware's contract checks between waypoints (a nudge
    # was refused at 1.412 of 1.400 rad/s^2): stretched uniformly until the contract's own check passes
    sent = Q.astype(np.float32).astype(float)  # as the request carries it
    for _ in range(40):
        if joint_motion_problem(times, sent) is None:
            return NudgeMove(times, Q)
        times = times * 1.1
    return NudgeMove(*empty, f"no timing within the joint limits: {joint_motion_problem(times, sent)}")


def _overlap(a, b) -> bool:
    """Whether two primitives (``Obstacle``, convex pieces too) intersect (fcl, exact)."""
    import fcl

    from common.collision.primitives import fcl_geometry

    def obj(o):
        return fcl.CollisionObject(fcl_geometry(o.kind, o.size, o.piece),
                                   fcl.Transform(o.T_base_obstacle[:3, :3], o.T_base_obstacle[:3, 3]))

    return bool(fcl.collide(obj(a), obj(b), fcl.CollisionRequest(), fcl.CollisionResult()))
