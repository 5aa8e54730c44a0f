"""``plan_path(request, cfg) -> PathReply``: the path phase (section 2.5), pure; deterministic unless the
time-bounded OMPL fallback runs.

1. Validate and resolve the request (``inputs``): bad input is ``ok=False`` with the reason.
2. Build the collision world once (``scene``): the cloud octree without the floor and the target's points,
   the fitted objects, the bin and drop-off walls.
3. For each ranked grasp, each IK branch in phi_s order (``sequence``): approach, lift, and the routes by the
   paper's method (direct, via sub-targets). Only when no grasp has a plan that way, the same again with the
   OMPL fallback allowed (``fallback_time_s`` a route, ``fallback_plan_s`` in all), so the fallback never
   replaces a paper route.
4. Time the plan (``timing``) and report every segment with its branch, phi_s, planner and check.
"""

from __future__ import annotations

import time

import numpy as np

from common.messages.path import PathRejection, PathReply, PathRequest, PathSegment, PathTimings
from common.messages.sim import GripperEvent
from common.parts import Catalogue
from common.robot import ACC_LIMITS, GRIPPER, VEL_LIMITS
from services.path.config import PathConfig
from services.path.inputs import InputProblem, default_catalogue, resolve
from services.path.motion import Piece, blend_pieces, time_path
from services.path.pick import Budget
from services.path.scene import build_world
from services.path.sequence import PickPlan, plan_pick

__all__ = ["plan_path"]

_RANK = {"direct": 0, "sub_target": 1, "ompl": 2}


def _q6(q: np.ndarray) -> tuple[float, ...]:
    return tuple(float(x) for x in q)


def _open_width(opening_m: float) -> float | None:
    """The first open event's finger gap [m]: the grasp's opening (the fingers were checked at it); None
    (fully open) when that is the gripper's maximum."""
    return None if opening_m >= GRIPPER.max_opening - 1e-9 else float(opening_m)


def _pieces(s, cfg: PathConfig) -> list[Piece]:
    """A segment's polylines as motion pieces: checked in its own context, the approach keeping most of its
    straight line to blends (the fingers arrive along the grasp's axis), a sweep at its TCP speed bound."""
    share = cfg.approach_blend_share if s.name == "approach" else 0.45
    cap = cfg.sweep_tcp_speed_m_s if s.name == "sweep" else None
    chk = (s.checker,) if s.checker is not None else ()
    return [Piece(np.asarray(p, dtype=float), chk, cap, share) for p in s.polylines]


def _timed(plan: PickPlan, q0: np.ndarray, cfg: PathConfig, opening_m: float
           ) -> tuple[np.ndarray, np.ndarray, list[PathSegment], list]:
    """Time the plan: the segments between two gripper dwells are one motion, its corners blended
    (``motion.blend_pieces``) and timed by TOPP-RA (``motion.time_path``) at the configured share of the
    joint limits. The gripper opens to ``opening_m`` [m] at the start (before the approach), closes at the
    close dwell and opens fully at the place. Returns (times (T,), q (T, 6), segments, gripper events)."""
    vmax, amax = VEL_LIMITS * cfg.velocity_scale, ACC_LIMITS * cfg.acceleration_scale
    times, qs = [np.zeros(1)], [np.asarray(q0, dtype=float).reshape(1, 6)]
    now = 0.0
    bounds: dict[int, tuple[float, float]] = {}
    events = [GripperEvent(time_s=0.0, command="open", width_m=_open_width(opening_m))]

    def move(group: list[int]) -> None:
        nonlocal now
        pieces, owner = [], []
        for i in group:
            ps = _pieces(plan.segments[i], cfg)
            pieces += ps
            owner += [i] * len(ps)
        if not pieces:
            return
        k = 0
        start = now
        for st in blend_pieces(pieces, cfg.blend_radius_rad):
            timed = time_path(st.q, vmax, amax, cfg.sample_period_s, st.caps, st.marks)
            times.append(now + timed.times[1:])
            qs.append(timed.q[1:])
            for t_mark in timed.mark_times:
                i = owner[k]
                t0 = bounds.get(i, (start, 0.0))[0]
                bounds[i] = (t0, now + t_mark)
                start = now + t_mark
                k += 1
            now += float(timed.times[-1])

    group: list[int] = []
    for i, s in enumerate(plan.segments):
        if s.dwell_s > 0:
            move(group)
            group = []
            bounds[i] = (now, now + s.dwell_s)
            events.append(GripperEvent(time_s=now, command="close" if s.name == "close" else "open"))
            now += s.dwell_s
            times.append(np.array([now]))
            qs.append(qs[-1][-1:].copy())
        else:
            group.append(i)
    move(group)
    segs, q_prev = [], np.asarray(q0, dtype=float)
    for i, s in enumerate(plan.segments):
        q_end = q_prev if s.dwell_s > 0 else s.polylines[-1][-1]
        t0, t1 = bounds.get(i, (now, now))
        segs.append(PathSegment(name=s.name, planner=s.planner, via=s.via, q_start_rad=_q6(q_prev),
                                q_end_rad=_q6(q_end), branch=s.branch, phi_s_rad=s.phi_s_rad, cost_rad=s.cost_rad,
                                t_start_s=t0, t_end_s=t1, check="free", n_checked=s.n_checked,
                                blocked=s.blocked))
        q_prev = np.asarray(q_end, dtype=float)
    return np.concatenate(times), np.vstack(qs), segs, events


def plan_path(req: PathRequest, cfg: PathConfig, catalogue: Catalogue | None = None) -> PathReply:
    """Plan the pick and place of ``req.target_id`` with the first ranked grasp that has a free plan."""
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    rejections: list[PathRejection] = []

    def refuse(reason: str) -> PathReply:
        timings["total_s"] = time.perf_counter() - t0
        return PathReply(request_id=req.request_id, ok=False, reason=reason, rejections=rejections,
                         timings=PathTimings(**timings))

    catalogue = catalogue or default_catalogue(cfg.catalogue_file)
    q_wait = np.asarray(req.q_wait_rad, dtype=float) if req.q_wait_rad is not None else cfg.q_wait
    subs = req.sub_targets if req.sub_targets is not None else cfg.sub_targets
    T_place = (req.T_base_place or cfg.T_base_place).to_matrix()
    try:
        res = resolve(req, subs, T_place, q_wait, catalogue)
    except InputProblem as exc:
        rejections.append(PathRejection(stage="input", reason=str(exc)))
        return refuse(str(exc))
    timings["ik_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    world = build_world(np.asarray(req.cloud), req.objects, req.target_id, catalogue, cfg, req.bin, req.dropoff)
    timings["scene_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    budget = Budget(cfg.fallback_plan_s, False)
    plan, gi = None, -1
    passes = (False, True) if req.allow_fallback else (False,)
    for fallback in passes:
        budget.enabled = fallback
        for i, grasp in enumerate(req.grasps[:cfg.max_grasps]):
            plan = plan_pick(i, grasp, world, res, cfg, budget, rejections)
            if plan is not None:
                gi = i
                break
        if plan is not None:
            break
    timings["fallback_s"] = budget.used_s
    timings["routes_s"] = time.perf_counter() - t2 - budget.used_s
    n_checked = sum(s.n_checked for s in plan.segments) if plan else 0
    if plan is None:
        tried = min(len(req.grasps), cfg.max_grasps)
        first = rejections[0] if rejections else None
        why = f"grasp {first.grasp_index} branch {first.branch} {first.stage}: {first.reason}" if first else "-"
        fb = f", fallback {budget.used_s:.2f} s" if budget.calls else ""
        return refuse(f"no free plan for any of {tried} grasp(s) ({len(rejections)} rejections{fb}); "
                      f"least-phi_s branch: {why}")
    t3 = time.perf_counter()
    t_all, q_all, segs, events = _timed(plan, res.q_current, cfg, req.grasps[gi].opening_m)
    timings["timing_s"] = time.perf_counter() - t3
    timings["total_s"] = time.perf_counter() - t0
    planner = max((s.planner for s in segs if s.planner in _RANK), key=_RANK.__getitem__, default="direct")
    return PathReply(
        request_id=req.request_id, ok=True, times_s=tuple(float(t) for t in t_all), q_rad=q_all.astype(np.float32),
        gripper=tuple(events), segments=segs, grasp_index=gi, branch=plan.branch, phi_s_rad=plan.phi_s_rad,
        planner=planner, total_cost_rad=float(sum(s.cost_rad for s in segs)), duration_s=float(t_all[-1]),
        n_checked=n_checked, rejections=rejections, timings=PathTimings(**timings))
