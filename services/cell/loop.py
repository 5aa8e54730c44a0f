"""The paper's loop (Fig. 2), the cell's only job: measure -> recognise -> choose the target -> grasp -> path
-> execute the pick -> verify held -> lift and transfer -> verify held and lifted -> place -> measure again,
until recognition finds nothing.

Every call has a timeout; a service that vanished is waited for (the supervisor restarts it) and the call
retried; a bounded number of attempts per object and per session, and of cycles without progress, ends the
session with a reason. The ground truth is never read here, only what the hardware reports. The calls
themselves and the session's state are ``services.cell.session``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from common.errors import BusError
from common.messages.cell import CellEvent, PhaseTimes, RunReply, RunRequest
from common.messages.path import PathReply
from common.messages.recognition import Detection
from common.messages.sim import ExecuteReply, ResetReply, ResetRequest
from common.robot import Q_WAIT
from services.cell.ahead import Ahead, Background, near_change, plan_ahead, plan_target
from services.cell.calls import ServiceLost
from services.cell.choose import order_targets
from services.cell.config import CellConfig
from services.cell.records import record
from services.cell.recover import nudge_target
from services.cell.session import Measured, Session, named_objects
from services.cell.trajectory import from_here, part_phases, split_pick_place, with_target

__all__ = ["eligible", "run_session", "target_key"]

log = logging.getLogger(__name__)


def run_session(bus: Any, cfg: CellConfig, req: RunRequest, emit: Callable[[CellEvent], None],
                current_q: Callable[[], tuple[float, ...] | None] = lambda: None) -> RunReply:
    """Clear the scene of ``req``; never raises for expected failures (they end the session with a reason).
    ``current_q()`` is the arm's last reported configuration (the joint_state stream), if any."""
    s = Session(bus, cfg, req, emit)
    s.q_now = tuple(float(x) for x in Q_WAIT) if req.reset else (current_q() or tuple(float(x) for x in Q_WAIT))
    t_start = time.perf_counter()
    s.emit("session_start", message=f"scene {req.scene.name if req.scene else 'paper (default)'}")
    n_objects, remaining, stop = 0, 0, ""
    bin_spec = req.scene.bin if req.scene else None
    try:
        if req.reset:
            reset, _ = s.timed("reset", lambda: s.calls.call("sim/reset", ResetRequest(scene=req.scene),
                                                              ResetReply, cfg.timeouts.reset_s))
            if not reset.ok:
                raise _Stop(f"the hardware could not load the scene: {reset.reason}")
            n_objects = len(reset.objects)
        stop = _loop(s, req.max_cycles or cfg.max_cycles, bin_spec)
    except _Stop as why:
        stop = str(why)
    except (ServiceLost, BusError) as exc:
        stop = f"unrecoverable: {exc}"
    if s.clock.compute_s or any(s.clock.robot.values()):  # the last cycle: its scan found nothing, or it stopped
        s.cycle_times.append(s.clock.close(s.cycle, False))
    remaining = s.remaining
    picked = sum(p.result == "picked" for p in s.picks)
    executed = sum(p.result not in _NOT_ATTEMPTS for p in s.picks)
    nudges = sum(p.result == "nudged" for p in s.picks)
    # cleared means measured and found nothing left: a scene the hardware could not load, or a scan or
    # recognition that failed before any pick, is no success
    ok = picked > 0 or (s.measured and remaining == 0)
    reply = RunReply(ok=ok, reason="" if ok else stop,
                     session=req.session, picks=s.picks, picked=picked, attempts=executed,
                     unplanned=len(s.picks) - executed - nudges, nudges=nudges, cycles=s.cycle,
                     objects_in_scene=n_objects, remaining_detected=remaining,
                     contacts_non_target=sum(len(p.contacts) for p in s.picks), stop_reason=stop,
                     wall_s=time.perf_counter() - t_start, waits=s.calls.waits, cycle_times=s.cycle_times)
    s.emit("session_end", ok=reply.ok, duration_s=reply.wall_s, message=f"{picked} picked; {stop}")
    return reply


class _Stop(Exception):
    pass


_UNPLANNED = ("no_grasp", "no_path", "error")
_NOT_ATTEMPTS = (*_UNPLANNED, "nudged")  # a nudge moves the hardware but is not a pick attempt


def _loop(s: Session, max_cycles: int, bin_spec) -> str:
    cfg = s.cfg
    failures: dict[str, int] = {}  # a coarse key of the object's position -> failed attempts
    # planning failures (no grasp, no path) hold only while the pile stays as it was: once something is
    # picked or nudged, an object hemmed in by it is planned again (key -> pile changes at the failure)
    unplanned: dict[str, int] = {}
    failed_cycles = 0
    s.remaining = 0
    while s.cycle < max_cycles:
        s.cycle += 1
        s.emit("cycle_start")
        scan, t_scan = s.scan(s.changed_at)
        if not scan.ok:
            raise _Stop(f"scan failed: {scan.reason}")
        ahead, s.ahead = s.ahead, None
        # a plan made ahead starts where the re-scan over its predecessor ends: not after more views
        usable = ahead is not None and scan.cells is not None and not scan.more_views and not near_change(
            ahead.det, scan.cells, cfg.ahead_radius_m)
        if ahead is not None and not usable:
            why = (f"a neighbour moved: {scan.more_views} views swept again" if scan.more_views else
                   f"the pile changed within {cfg.ahead_radius_m * 1e3:.0f} mm of it")
            s.emit("target", ok=False, message=f"the plan made ahead for {ahead.oid} is dropped: {why}")
        if usable:
            picked = _run_ahead(s, ahead, scan, t_scan, failures, bin_spec)
            failed_cycles = 0 if picked else failed_cycles + 1
            stop = _end_cycle(s, picked, failed_cycles)
            if stop:
                return stop
            continue
        rec, t_rec = s.recognize(scan, bin_spec)
        if not rec.ok:
            raise _Stop(f"recognition failed: {rec.reason}")
        if not rec.detections and scan.changed_cells >= 0:  # a re-scan found nothing: make sure with every view
            scan, t_more = s.scan()
            if not scan.ok:
                raise _Stop(f"scan failed: {scan.reason}")
            rec, t_rec2 = s.recognize(scan, bin_spec)
            t_scan, t_rec = t_scan + t_more, t_rec + t_rec2
            if not rec.ok:
                raise _Stop(f"recognition failed: {rec.reason}")
        s.changed_at = []  # the next cycle scans every view unless this one picks
        s.measured = True
        s.remaining = len(rec.detections)
        if not rec.detections:
            return "recognition finds nothing: the pile is cleared"
        objs = named_objects(rec.detections)
        changes = sum(p.result in ("picked", "nudged") for p in s.picks)
        order = eligible(rec.detections, order_targets(rec.detections, cfg.target_policy, cfg.upper_tolerance_m),
                         failures, unplanned, changes, cfg.attempts_per_object)
        if not order:
            return (f"every remaining object failed {cfg.attempts_per_object} attempts or has no grasp or path "
                    f"in the pile as it is ({s.remaining} left)")
        picked = _attempt(s, objs, order, scan, t_scan, t_rec, failures, bin_spec)
        for p in s.picks:
            if p.cycle == s.cycle and p.result in _UNPLANNED:
                unplanned[target_key(p)] = changes
        # a nudge is progress too (the object is re-measured where it rolled to)
        failed_cycles = 0 if picked or (s.picks and s.picks[-1].result == "nudged" and s.picks[-1].cycle == s.cycle) \
            else failed_cycles + 1
        stop = _end_cycle(s, picked, failed_cycles)
        if stop:
            return stop
    return f"cycle bound of {max_cycles} reached"


def _end_cycle(s: Session, picked: bool, failed_cycles: int) -> str:
    """Close the cycle's clock; the reason to stop the session, if any ("" to go on)."""
    s.cycle_times.append(s.clock.close(s.cycle, bool(picked)))
    s.emit("cycle_end", ok=picked)
    if failed_cycles >= s.cfg.max_failed_cycles:
        return f"{failed_cycles} cycles in a row without a pick ({s.remaining} objects left)"
    if sum(p.result not in _NOT_ATTEMPTS for p in s.picks) >= s.cfg.max_attempts:
        return f"attempt budget of {s.cfg.max_attempts} used ({s.remaining} objects left)"
    return ""


def _same(a: Detection, b: Detection, tol_m: float = 0.03) -> bool:
    return a.model_id == b.model_id and float(np.linalg.norm(np.subtract(a.T_base_object.position_m,
                                                                          b.T_base_object.position_m))) < tol_m


def _run_ahead(s: Session, ahead: Ahead, scan: Measured, t_scan: float, failures: dict[str, int], bin_spec) -> bool:
    """Pick the target planned ahead at once (the re-scan found its surroundings unchanged), while the
    re-scan is recognised and the next target planned in the background."""
    oid, det = ahead.oid, ahead.det
    key = target_key(det)
    attempt = failures.get(key, 0) + 1
    s.emit("target", message=f"{oid} {det.model_id} at {np.round(np.asarray(det.T_base_object.position_m) * 1e3)}"
           f" mm, planned ahead (attempt {attempt})")

    def recognise():
        rec, _ = s.recognize(scan, bin_spec)
        s.prior = [d for d in rec.detections if not _same(d, det)] if rec.ok else []
        return rec, list(s.prior)

    bg = _plan_next(s, recognise, scan.points, bin_spec, det, failures, 0.0)
    grasps, plan, times = ahead.planned
    done = _pick_and_place(s, plan, det, times.model_copy(update={"scan_s": t_scan}))
    picked, rec = _finish(s, bg, done, oid, det, key, attempt, grasps, plan, failures)
    if rec is not None and not rec.ok:
        raise _Stop(f"recognition failed: {rec.reason}")
    if rec is not None:
        s.measured = True
        s.remaining = len(rec.detections) - int(picked)
    return picked


def eligible(dets: list[Detection], order: list[int], failures: dict[str, int], unplanned: dict[str, int],
             changes: int, attempts_per_object: int) -> list[int]:
    """The targets of ``order`` still worth trying: fewer than ``attempts_per_object`` executed failures, and
    no planning failure since the pile last changed (``changes``: picks and nudges so far)."""
    return [i for i in order if failures.get(target_key(dets[i]), 0) < attempts_per_object
            and unplanned.get(target_key(dets[i])) != changes]


def target_key(d: Detection) -> str:
    """A coarse key of a detection's model and position (30 mm cells): the same object across re-scans."""
    p = np.round(np.asarray(d.T_base_object.position_m) / 0.03).astype(int)
    return f"{d.model_id}@{p[0]},{p[1]},{p[2]}"


class _Executed(NamedTuple):
    result: str
    reason: str
    replies: list[ExecuteReply]
    times: PhaseTimes


def _pick_and_place(s: Session, plan: PathReply, det: Detection, times: PhaseTimes) -> _Executed:
    """Execute the pick (to the end of the close), verify the object is held, transfer it over the drop-off
    (the lift and the move, one blended motion), verify it is still held and was lifted, release it (the
    paper's verification before placing). After a failed pick the arm backs off through the rest of the plan
    (it lifts, opens and retreats)."""
    parts = split_pick_place(plan, det.T_base_object)
    ph_pick, ph_transfer, ph_release = part_phases(plan)
    settle = s.cfg.settle_s
    pick, t_pick = s.execute("pick", parts.pick, ph_pick, settle)
    times = times.model_copy(update={"pick_s": t_pick})
    replies = [pick]
    # the hardware matched the detection to one of its objects (or not); later parts name what it holds
    mine = pick.held or pick.target
    if not (pick.ok and pick.held is not None):
        if pick.stopped:
            s.clear_stop("backing off through the rest of the plan after a stopped pick")
        q_at = np.asarray(pick.q_final_rad, dtype=float) if pick.duration_s > 0 else None  # a refused pick: none
        for part, ph in ((from_here(parts.transfer, q_at), ph_transfer), (parts.release, ph_release)):
            back, _ = s.execute("place", with_target(part, mine), ph, settle)
            replies.append(back)
            if not back.ok:
                break
        return _Executed("not_held" if pick.ok else "execute_failed",
                         pick.reason or "nothing between the fingers after closing", replies, times)
    transfer, t_transfer = s.execute("place", with_target(parts.transfer, mine), ph_transfer, settle)
    still = transfer.ok and transfer.completed and transfer.held == pick.held
    if transfer.stopped:
        s.clear_stop("releasing after a stopped transfer")
    release, t_release = s.execute("place", with_target(parts.release, mine), ph_release, settle)
    if release.stopped:
        s.clear_stop("a stopped release: the next cycle starts from where the arm is")
    replies += [transfer, release]
    times = times.model_copy(update={"place_s": t_transfer + t_release})
    if not still:
        if transfer.ok and transfer.completed:
            return _Executed("dropped", f"{pick.held} not held over the drop-off (held: {transfer.held}, lifted "
                             f"{transfer.lifted_m * 1e3:.0f} mm)", replies, times)
        return _Executed("execute_failed", transfer.reason or "transfer not completed", replies, times)
    if transfer.lifted_m < s.cfg.min_lift_m:
        return _Executed("not_held", f"held {pick.held}, lifted {transfer.lifted_m * 1e3:.0f} mm", replies, times)
    if not (release.ok and release.completed):
        return _Executed("execute_failed", release.reason or "place not completed", replies, times)
    return _Executed("picked", "", replies, times)


def _plan_next(s: Session, recognise, cloud: np.ndarray, bin_spec, busy: Detection, failures: dict[str, int],
               t_rec: float) -> Background | None:
    """Start planning the next target in the background (``recognise()`` -> (recognition reply or None,
    detections) first): while the arm picks ``busy``."""
    if not (s.cfg.ahead and s.cfg.rescan):
        return None
    table = s.cfg.table_z_m + s.cfg.table_band_m

    def work():
        rec, dets = recognise()
        if not dets:
            return rec, None
        pts = cloud if rec is None else cloud[cloud[:, 2] > table]
        return rec, plan_ahead(s, dets, pts, bin_spec, busy, lambda d: failures.get(target_key(d), 0) > 0,
                               PhaseTimes(recognize_s=t_rec if rec is None else rec.timings.total_s))
    return Background(work)


def _finish(s: Session, bg: Background | None, done, oid: str, det: Detection, key: str, attempt: int, grasps,
            plan, failures: dict[str, int]):
    """Record the executed attempt; take the background's plan for the next cycle (a clean pick only) and
    count its compute as hidden up to the robot time of the motion it ran beside. Returns (picked, the
    background's recognition reply or None)."""
    rec, nxt = bg.join() if bg is not None else (None, None)
    if bg is not None:
        s.clock.hidden_s += min(bg.wall_s, sum(r.duration_s for r in done.replies))
    picked = done.result == "picked"
    failures[key] = 0 if picked else attempt
    s.ahead = nxt if picked else None
    if picked:
        s.prior = [d for d in s.prior if d is not det]
        s.changed_at = [det]  # re-scan: the pile changed there
    s.picks.append(record(s.cycle, attempt, oid, det, done.times, done.result, done.reason, grasps, plan,
                          done.replies))
    s.emit("pick_result", ok=picked, pick=s.picks[-1])
    return picked, rec


def _attempt(s: Session, objs, order: list[int], scan: Measured, t_scan: float, t_rec: float,
             failures: dict[str, int], bin_spec) -> bool:
    """Try targets in order until one is picked or one fails after execution (the pile changed: re-scan)."""
    # the planners check the table as a plane; its points (most of a scan) would only be noise to them
    cloud = scan.points[scan.points[:, 2] > s.cfg.table_z_m + s.cfg.table_band_m]
    hemmed = []  # no grasp because of a neighbour: (oid, det, times, attempt)
    for idx in order:
        oid, det = objs[idx]
        key = target_key(det)
        attempt = failures.get(key, 0) + 1
        s.emit("target", message=f"{oid} {det.model_id} at {np.round(np.asarray(det.T_base_object.position_m) * 1e3)}"
               f" mm, e {det.e_mm:.1f} mm (attempt {attempt})")
        planned = plan_target(s, oid, objs, cloud, bin_spec, PhaseTimes(scan_s=t_scan, recognize_s=t_rec))
        grasps, plan, times = planned
        if plan is None:
            s.picks.append(record(s.cycle, attempt, oid, det, times, "no_grasp", grasps.reason))
            s.emit("pick_result", ok=False, pick=s.picks[-1])
            if grasps.rejected.get("bin_wall", 0) and nudge_target(s, oid, det, objs, cloud, bin_spec, times, attempt):
                return False  # the object moved: measure again
            if grasps.rejected.get("hand_object", 0):
                hemmed.append((oid, det, times, attempt))
            continue
        if not plan.ok:
            s.picks.append(record(s.cycle, attempt, oid, det, times, "no_path", plan.reason, grasps, plan))
            s.emit("pick_result", ok=False, pick=s.picks[-1])
            continue
        bg = _plan_next(s, lambda objs=objs: (None, [d for _, d in objs]), cloud, bin_spec, det, failures, t_rec)
        done = _pick_and_place(s, plan, det, times)
        return _finish(s, bg, done, oid, det, key, attempt, grasps, plan, failures)[0]
    # nothing could be picked: roll a cylinder hemmed in by a neighbour away from it (then measure again)
    for oid, det, times, attempt in hemmed:
        if nudge_target(s, oid, det, objs, cloud, bin_spec, times, attempt, from_neighbour=True):
            break
    return False
