"""The whole pick for one grasp: IK branches of the pre-grasp in phi_s order, each tried through the full
segment sequence (``services.path.pick``) until one is free end to end.

The paper's cost: the branch of least phi_s (Eq. 3) from the waiting posture at the pre-grasp, among the
branches within the joint limits, is tried first; a branch is only passed over for a stated reason (its
approach or lift is blocked or singular, or no route reaches it), recorded as a rejection.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.kinematics import tcp_pose
from common.messages.path import PathGrasp, PathRejection
from services.path.config import PathConfig
from services.path.escape import escape_check, initial_contacts
from services.path.inputs import Resolved, ik_branches
from services.path.pick import Budget, PlannedSegment, Refusal, line_segment, plan_route_segment
from services.path.scene import (
    World,
    along_z,
    approach_checker,
    free_checker,
    hand_sweep_free,
    held_checker,
    object_names,
    transit_checker,
)

__all__ = ["PickPlan", "grasp_frames", "lowest_z", "over_rim", "plan_pick"]


class PickPlan(NamedTuple):
    """The segments of a plan (untimed), the branch used, the pre-grasp phi_s [rad]."""

    segments: list[PlannedSegment]
    branch: int
    phi_s_rad: float


def grasp_frames(grasp: PathGrasp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T_grasp, T_pregrasp, unit approach direction) in base; raise ValueError on a zero direction."""
    T = grasp.T_base_tcp.to_matrix()
    a = np.asarray(grasp.approach_dir if grasp.approach_dir is not None else T[:3, 2], dtype=float)
    n = float(np.linalg.norm(a))
    if not n > 1e-9:
        raise ValueError("approach_dir has zero length")
    a = a / n
    T_pre = T.copy()
    T_pre[:3, 3] -= grasp.pregrasp_distance_m * a
    return T, T_pre, a


def _place_tail(q_lift: np.ndarray, held, world: World, res: Resolved, cfg: PathConfig, budget: Budget,
                gi: int, branch: int, rejections: list[PathRejection]) -> list[PlannedSegment] | None:
    """to_place -> open -> retreat -> to_wait, trying the place branches in phi_s order."""
    free = free_checker(world, cfg)
    up = -res.T_place[:3, 2]  # back out along the hand's approach axis
    for pb, q_place in res.places:
        seg = plan_route_segment("to_place", q_lift, q_place, held, res.vias, cfg, budget, pb, res.q_wait,
                                 static=(False, True))
        if isinstance(seg, Refusal):
            rejections.append(PathRejection(grasp_index=gi, branch=branch, stage=seg.stage,
                                            reason=f"place branch {pb}: {seg.reason}"))
            continue
        retreat = line_segment("retreat", q_place, res.T_place, up, cfg.retreat_distance_m, free, cfg, static=True)
        if isinstance(retreat, Refusal):
            rejections.append(PathRejection(grasp_index=gi, branch=branch, stage="retreat", reason=retreat.reason))
            continue
        back = plan_route_segment("to_wait", retreat.polylines[0][-1], res.q_wait, free, res.vias, cfg, budget,
                                  -1, res.q_wait, static=(True, True))
        if isinstance(back, Refusal):
            rejections.append(PathRejection(grasp_index=gi, branch=branch, stage="to_wait", reason=back.reason))
            continue
        opened = PlannedSegment("open", "gripper", (), [], pb, seg.phi_s_rad, 0.0, 0, cfg.gripper_open_s)
        return [seg, opened, retreat, back]
    return None


def _escaping_lift(world, q_grasp, T_grasp, a, grasp: PathGrasp, held, cfg: PathConfig, branch: int,
                   q_wait) -> PlannedSegment | None:
    """The lift out of the fitted neighbours the held part overlaps at the grasp (``services.path.escape``),
    or None when there is none or it stays in one."""
    name = "held:" + world.target_id

    def rebuild(pairs):
        return held_checker(world, q_grasp, grasp.opening_m, cfg, width_m=grasp.object_width_m, allow=pairs)

    pairs = initial_contacts(held, q_grasp, name, object_names(world), rebuild)
    if not pairs:
        return None
    lift = lift_segment(q_grasp, T_grasp, a, rebuild(pairs), cfg, branch, q_wait)
    if isinstance(lift, Refusal) or escape_check(lift, held, cfg) is not None:
        return None
    return lift


def lift_segment(q_grasp: np.ndarray, T_grasp: np.ndarray, a: np.ndarray, held, cfg: PathConfig, branch: int,
                 q_wait: np.ndarray) -> PlannedSegment | Refusal:
    """The lift from the grasp (``cfg.lift_mode``): back along the approach axis ``a``, straight up, a short
    retreat along the axis then up, or up and sideways; one segment, a polyline per straight part."""
    if cfg.lift_mode == "auto":
        first = None
        for mode in ("axis", "vertical", "retreat_vertical", "tilted"):
            seg = lift_segment(q_grasp, T_grasp, a, held, cfg.model_copy(update={"lift_mode": mode}), branch,
                               q_wait)
            if not isinstance(seg, Refusal):
                return seg
            first = first or seg
        return first
    up = np.array([0.0, 0.0, 1.0])
    if cfg.lift_mode == "axis":
        return line_segment("lift", q_grasp, T_grasp, -a, cfg.lift_distance_m, held, cfg, branch, q_wait)
    if cfg.lift_mode == "tilted":
        first = None
        toward = -T_grasp[:2, 3] / max(float(np.linalg.norm(T_grasp[:2, 3])), 1e-9)  # toward the robot's base
        side = np.array([-toward[1], toward[0]])
        cos_t, sin_t = np.cos(cfg.lift_tilt_rad), np.sin(cfg.lift_tilt_rad)
        for h in (toward, side, -side, -toward):
            seg = line_segment("lift", q_grasp, T_grasp, np.array([sin_t * h[0], sin_t * h[1], cos_t]),
                               cfg.lift_distance_m, held, cfg, branch, q_wait)
            if not isinstance(seg, Refusal):
                return seg
            first = first or seg
        return first
    retreat = min(cfg.lift_retreat_m, cfg.lift_distance_m) if cfg.lift_mode == "retreat_vertical" else 0.0
    parts, q, T = [], q_grasp, T_grasp
    for d, dist in ((-a, retreat), (up, cfg.lift_distance_m - retreat)):
        if dist <= 1e-6:
            continue
        seg = line_segment("lift", q, T, d, dist, held, cfg, branch, q_wait)
        if isinstance(seg, Refusal):
            return seg
        parts.append(seg)
        q = seg.polylines[0][-1]
        T = T.copy()
        T[:3, 3] += dist * d
    last = parts[-1]
    return last._replace(polylines=[p.polylines[0] for p in parts], cost_rad=sum(p.cost_rad for p in parts),
                         n_checked=sum(p.n_checked for p in parts))


def lowest_z(model, T_base_object: np.ndarray) -> float:
    """The lowest point [m] of the model's box (``half_extents_m`` about its origin) at ``T_base_object``."""
    h = np.asarray(model.half_extents_m, dtype=float)
    return float(T_base_object[2, 3] - np.abs(T_base_object[2, :3]) @ h)


def over_rim(lift: PlannedSegment, world: World, held, cfg: PathConfig, branch: int,
             q_wait: np.ndarray) -> PlannedSegment:
    """The lift carried on straight up until the held part's lowest point clears the bin's rim by
    ``cfg.rim_clearance_m`` (``World.rim_z_m``), one more straight part; the lift as it is when it clears
    already, there is no bin, or the way up is blocked (the routes take it from there)."""
    if world.rim_z_m is None:
        return lift
    q_end = lift.polylines[-1][-1]
    T_end = tcp_pose(q_end)
    risen = float(T_end[2, 3] - tcp_pose(lift.polylines[0][0])[2, 3])
    need = world.rim_z_m + cfg.rim_clearance_m - (lowest_z(world.model, world.T_base_target) + risen)
    if need <= 1e-3:
        return lift
    up = line_segment("lift", q_end, T_end, np.array([0.0, 0.0, 1.0]), need, held, cfg, branch, q_wait)
    if isinstance(up, Refusal):
        return lift
    return lift._replace(polylines=[*lift.polylines, up.polylines[0]], cost_rad=lift.cost_rad + up.cost_rad,
                         n_checked=lift.n_checked + up.n_checked)


def plan_pick(gi: int, grasp: PathGrasp, world: World, res: Resolved, cfg: PathConfig, budget: Budget,
              rejections: list[PathRejection]) -> PickPlan | None:
    """The first branch (phi_s order) with a free plan end to end, or None (reasons in ``rejections``)."""
    def reject(branch: int, stage: str, reason: str) -> None:
        rejections.append(PathRejection(grasp_index=gi, branch=branch, stage=stage, reason=reason))

    try:
        T_grasp, T_pre, a = grasp_frames(grasp)
    except ValueError as exc:
        reject(-1, "input", str(exc))
        return None
    branches = ik_branches(T_pre, res.q_wait)
    if not branches:
        reject(-1, "ik", f"pre-grasp {T_pre[:3, 3].round(4).tolist()} m: no IK branch within the joint limits")
        return None
    exact = along_z(T_grasp, a)  # the hand's sweep is exact (the grasp planner's check), branch-independent
    if exact:
        free, why = hand_sweep_free(world, T_grasp, a, grasp.opening_m, grasp.pregrasp_distance_m, cfg)
        if not free:
            reject(-1, "approach", why)
            return None
    transit = transit_checker(world, grasp.opening_m, cfg)
    approach_chk = approach_checker(world, grasp.opening_m, cfg, hand_exact=exact)
    for b, q_pre, phi in branches:
        approach = line_segment("approach", q_pre, T_pre, a, grasp.pregrasp_distance_m, approach_chk, cfg, b,
                                res.q_wait)
        if isinstance(approach, Refusal):
            reject(b, "approach", approach.reason)
            continue
        q_grasp = approach.polylines[0][-1]
        held = held_checker(world, q_grasp, grasp.opening_m, cfg, width_m=grasp.object_width_m)
        lift = lift_segment(q_grasp, T_grasp, a, held, cfg, b, res.q_wait)
        if isinstance(lift, Refusal) and cfg.escape_m > 0:
            lift = _escaping_lift(world, q_grasp, T_grasp, a, grasp, held, cfg, b, res.q_wait) or lift
        if isinstance(lift, Refusal):
            reject(b, "lift", lift.reason)
            continue
        lift = over_rim(lift, world, held, cfg, b, res.q_wait)
        to_pre = plan_route_segment("to_pregrasp", res.q_current, q_pre, transit, res.vias, cfg, budget, b,
                                    res.q_wait, static=(True, False))
        if isinstance(to_pre, Refusal):
            reject(b, "to_pregrasp", to_pre.reason)
            continue
        tail = _place_tail(lift.polylines[-1][-1], held, world, res, cfg, budget, gi, b, rejections)
        if tail is None:
            continue
        close = PlannedSegment("close", "gripper", (), [], b, approach.phi_s_rad, 0.0, 0, cfg.gripper_close_s)
        return PickPlan([to_pre, approach, close, lift, *tail], b, phi)
    return None
