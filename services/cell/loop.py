"""The paper's loop (Fig. 2), the cell's only job: measure -> recognise -> choose the target -> grasp -> path
-> execute the pick -> verify held and lifted -> place -> measure again, until recognition finds nothing.

Every call has a timeout; a service that vanished is waited for (the supervisor restarts it) and the call
retried; a bounded number of attempts per object and per session, and of cycles without progress, ends the
session with a reason. The ground truth is never read here, only what the hardware reports.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from common.errors import BusError, RemoteError
from common.messages.cell import CellEvent, PhaseTimes, PickRecord, RunReply, RunRequest
from common.messages.grasp import GraspObject, GraspOptions, GraspReply, GraspRequest
from common.messages.path import PathGrasp, PathObject, PathReply, PathRequest
from common.messages.recognition import Detection, RecognizeReply, RecognizeRequest, Scan
from common.messages.sim import (
    ExecuteReply,
    ResetReply,
    ResetRequest,
    ScanReply,
    ScanRequest,
)
from common.robot import Q_WAIT
from services.cell.calls import ResilientCaller, ServiceLost
from services.cell.choose import order_targets
from services.cell.config import CellConfig
from services.cell.records import record
from services.cell.recover import nudge_target
from services.cell.trajectory import split_pick_place, with_target

__all__ = ["eligible", "run_session"]

log = logging.getLogger(__name__)


def _scans(reply: ScanReply) -> list[Scan]:
    out, start = [], 0
    for n in reply.view_counts or (len(reply.points),):
        out.append(Scan(points=reply.points[start:start + n], origins=reply.origins[start:start + n]))
        start += n
    return out


def workspace(cfg: CellConfig, bin_spec) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The box recognition looks in [m]: the bin and its walls plus a margin, else the configured workspace
    (most of a scan is table far from the pile)."""
    if bin_spec is None:
        return cfg.workspace_min_m, cfg.workspace_max_m
    cx, cy = bin_spec.center_xy_m
    hx = bin_spec.inner_size_xy_m[0] / 2 + bin_spec.wall_thickness_m + cfg.bin_margin_m
    hy = bin_spec.inner_size_xy_m[1] / 2 + bin_spec.wall_thickness_m + cfg.bin_margin_m
    return (cx - hx, cy - hy, cfg.workspace_min_m[2]), (cx + hx, cy + hy, cfg.workspace_max_m[2])


def _objects(dets: list[Detection]) -> list[tuple[str, Detection]]:
    return [(f"obj{i}", d) for i, d in enumerate(dets)]


class _Session:
    def __init__(self, bus: Any, cfg: CellConfig, req: RunRequest, emit: Callable[[CellEvent], None]):
        self.bus, self.cfg, self.req = bus, cfg, req
        self.emit_fn = emit
        self.calls = ResilientCaller(bus, cfg.call_retries, cfg.timeouts.service_return_s,
                                     on_wait=lambda s, why: self.emit("service_wait", ok=False,
                                                                      message=f"waiting for {s}: {why}"),
                                     stateful=cfg.stateful_services)
        self.picks: list[PickRecord] = []
        self.prior: list[Detection] = []
        self.cycle = 0
        self.q_now = None
        self.nudges: dict[str, int] = {}  # model, wall and place along it -> nudges done
        self._catalogue = None

    @property
    def catalogue(self):
        if self._catalogue is None:
            from common.catalogue import load_catalogue

            self._catalogue = load_catalogue()
        return self._catalogue

    def emit(self, kind: str, **kw: Any) -> None:
        self.emit_fn(CellEvent(session=self.req.session, kind=kind, cycle=self.cycle, **kw))

    def timed(self, phase: str, fn: Callable[[], Any]) -> tuple[Any, float]:
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        ok = getattr(out, "ok", True)
        self.emit("phase", phase=phase, duration_s=dt, ok=ok, message=getattr(out, "reason", ""))
        return out, dt

    # -- the phases ------------------------------------------------------------------------------------
    def scan(self) -> tuple[ScanReply, float]:
        t = self.cfg.timeouts
        return self.timed("scan", lambda: self.calls.call(
            "sim/scan", ScanRequest(viewpoints=self.cfg.viewpoints), ScanReply, t.scan_s))

    def recognize(self, scan: ScanReply, bin_spec) -> tuple[RecognizeReply, float]:
        lo, hi = workspace(self.cfg, bin_spec)
        # the paper re-recognises after every pick; what was seen last time (less what was picked) seeds it
        req = RecognizeRequest(scans=_scans(scan), model_ids=list(self.cfg.model_ids), crop_min_m=lo, crop_max_m=hi,
                               prior=self.prior)
        rec, dt = self.timed("recognize", lambda: self.calls.call(
            "recognition/recognize", req, RecognizeReply, self.cfg.timeouts.recognize_s))
        self.prior = list(rec.detections) if rec.ok else []
        return rec, dt

    def grasp(self, target: str, objs: list[tuple[str, Detection]], cloud: np.ndarray, bin_spec):
        req = GraspRequest(target_id=target, objects=[GraspObject(object_id=i, model_id=d.model_id,
                                                                  T_base_object=d.T_base_object) for i, d in objs],
                           cloud=cloud, bin=bin_spec, options=GraspOptions(max_grasps=self.cfg.grasps_to_try))
        return self.timed("grasp", lambda: self.calls.call("grasp/plan", req, GraspReply,
                                                           self.cfg.timeouts.grasp_s))

    def path(self, target: str, objs, cloud: np.ndarray, grasps: GraspReply, bin_spec
             ) -> tuple[PathReply, float]:
        pg = [PathGrasp(T_base_tcp=g.T_base_hand, approach_dir=g.approach_dir,
                        pregrasp_distance_m=g.pre_grasp_distance_m, opening_m=g.opening_m,
                        object_width_m=g.object_width_m, pattern=g.pattern, q_rad=g.q_rad, branch=g.ik_branch,
                        phi_s_rad=g.phi_s_rad)
              for g in grasps.grasps[:self.cfg.grasps_to_try]]
        req = PathRequest(grasps=pg, q_current_rad=self.q_now, cloud=cloud, target_id=target, bin=bin_spec,
                          objects=[PathObject(object_id=i, model_id=d.model_id, T_base_object=d.T_base_object)
                                   for i, d in objs])
        return self.timed("path", lambda: self.calls.call("path/plan", req, PathReply, self.cfg.timeouts.path_s))

    def execute(self, phase: str, req) -> tuple[ExecuteReply, float]:
        out, dt = self.timed(phase, lambda: self.calls.call("sim/execute", req, ExecuteReply,
                                                            self.cfg.timeouts.execute_s))
        if out.ok:
            self.q_now = tuple(out.q_final_rad)
        return out, dt


def run_session(bus: Any, cfg: CellConfig, req: RunRequest, emit: Callable[[CellEvent], None],
                current_q: Callable[[], tuple[float, ...] | None] = lambda: None) -> RunReply:
    """Clear the scene of ``req``; never raises for expected failures (they end the session with a reason).
    ``current_q()`` is the arm's last reported configuration (the joint_state stream), if any."""
    s = _Session(bus, cfg, req, emit)
    s.remaining = 0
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
    remaining = s.remaining
    picked = sum(p.result == "picked" for p in s.picks)
    executed = sum(p.result not in _NOT_ATTEMPTS for p in s.picks)
    nudges = sum(p.result == "nudged" for p in s.picks)
    reply = RunReply(ok=picked > 0 or remaining == 0, reason=stop if picked == 0 and remaining else "",
                     session=req.session, picks=s.picks, picked=picked, attempts=executed,
                     unplanned=len(s.picks) - executed - nudges, nudges=nudges, cycles=s.cycle,
                     objects_in_scene=n_objects, remaining_detected=remaining,
                     contacts_non_target=sum(len(p.contacts) for p in s.picks), stop_reason=stop,
                     wall_s=time.perf_counter() - t_start, waits=s.calls.waits)
    s.emit("session_end", ok=reply.ok, duration_s=reply.wall_s, message=f"{picked} picked; {stop}")
    return reply


class _Stop(Exception):
    pass


_UNPLANNED = ("no_grasp", "no_path", "error")
_NOT_ATTEMPTS = (*_UNPLANNED, "nudged")  # a nudge moves the hardware but is not a pick attempt


def _loop(s: _Session, max_cycles: int, bin_spec) -> str:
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
        scan, t_scan = s.scan()
        if not scan.ok:
            raise _Stop(f"scan failed: {scan.reason}")
        rec, t_rec = s.recognize(scan, bin_spec)
        if not rec.ok:
            raise _Stop(f"recognition failed: {rec.reason}")
        s.remaining = len(rec.detections)
        if not rec.detections:
            return "recognition finds nothing: the pile is cleared"
        objs = _objects(rec.detections)
        changes = sum(p.result in ("picked", "nudged") for p in s.picks)
        order = eligible(rec.detections, order_targets(rec.detections, cfg.target_policy, cfg.upper_tolerance_m),
                         failures, unplanned, changes, cfg.attempts_per_object)
        if not order:
            return (f"every remaining object failed {cfg.attempts_per_object} attempts or has no grasp or path "
                    f"in the pile as it is ({s.remaining} left)")
        picked = _attempt(s, objs, order, scan, t_scan, t_rec, failures, bin_spec)
        for p in s.picks:
            if p.cycle == s.cycle and p.result in _UNPLANNED:
                unplanned[_key(p)] = changes
        # a nudge is progress too (the object is re-measured where it rolled to)
        failed_cycles = 0 if picked or (s.picks and s.picks[-1].result == "nudged" and s.picks[-1].cycle == s.cycle) \
            else failed_cycles + 1
        s.emit("cycle_end", ok=picked)
        if failed_cycles >= cfg.max_failed_cycles:
            return f"{failed_cycles} cycles in a row without a pick ({s.remaining} objects left)"
        if sum(p.result not in _NOT_ATTEMPTS for p in s.picks) >= cfg.max_attempts:
            return f"attempt budget of {cfg.max_attempts} used ({s.remaining} objects left)"
    return f"cycle bound of {max_cycles} reached"


def eligible(dets: list[Detection], order: list[int], failures: dict[str, int], unplanned: dict[str, int],
             changes: int, attempts_per_object: int) -> list[int]:
    """The targets of ``order`` still worth trying: fewer than ``attempts_per_object`` executed failures, and
    no planning failure since the pile last changed (``changes``: picks and nudges so far)."""
    return [i for i in order if failures.get(_key(dets[i]), 0) < attempts_per_object
            and unplanned.get(_key(dets[i])) != changes]


def _key(d: Detection) -> str:
    p = np.round(np.asarray(d.T_base_object.position_m) / 0.03).astype(int)
    return f"{d.model_id}@{p[0]},{p[1]},{p[2]}"


def _attempt(s: _Session, objs, order: list[int], scan: ScanReply, t_scan: float, t_rec: float,
             failures: dict[str, int], bin_spec) -> bool:
    """Try targets in order until one is picked or one fails after execution (the pile changed: re-scan)."""
    # the planners check the table as a plane; its points (most of a scan) would only be noise to them
    cloud = scan.points[scan.points[:, 2] > s.cfg.table_z_m + s.cfg.table_band_m]
    hemmed = []  # no grasp because of a neighbour: (oid, det, times, attempt)
    for idx in order:
        oid, det = objs[idx]
        key = _key(det)
        attempt = failures.get(key, 0) + 1
        s.emit("target", message=f"{oid} {det.model_id} at {np.round(np.asarray(det.T_base_object.position_m) * 1e3)}"
               f" mm, e {det.e_mm:.1f} mm (attempt {attempt})")
        times = PhaseTimes(scan_s=t_scan, recognize_s=t_rec)
        try:
            grasps, t_g = s.grasp(oid, objs, cloud, bin_spec)
        except RemoteError as exc:
            grasps, t_g = GraspReply(ok=False, reason=f"grasp service error: {exc}"), 0.0
        times = times.model_copy(update={"grasp_s": t_g})
        if not grasps.ok or not grasps.grasps:
            s.picks.append(record(s.cycle, attempt, oid, det, times, "no_grasp", grasps.reason))
            s.emit("pick_result", ok=False, pick=s.picks[-1])
            if grasps.rejected.get("bin_wall", 0) and nudge_target(s, oid, det, objs, cloud, bin_spec, times, attempt):
                return False  # the object moved: measure again
            if grasps.rejected.get("hand_object", 0):
                hemmed.append((oid, det, times, attempt))
            continue
        try:
            plan, t_p = s.path(oid, objs, cloud, grasps, bin_spec)
        except RemoteError as exc:
            plan, t_p = PathReply(ok=False, reason=f"path service error: {exc}"), 0.0
        times = times.model_copy(update={"path_s": t_p})
        if not plan.ok:
            s.picks.append(record(s.cycle, attempt, oid, det, times, "no_path", plan.reason, grasps, plan))
            s.emit("pick_result", ok=False, pick=s.picks[-1])
            continue
        parts = split_pick_place(plan, det.T_base_object)
        pick, t_pick = s.execute("pick", parts.pick)
        times = times.model_copy(update={"pick_s": t_pick})
        held_ok = pick.ok and pick.held is not None and pick.lifted_m >= s.cfg.min_lift_m
        exe = [pick]
        # the hardware matched the detection to one of its objects (or not); later parts name what it holds
        mine = pick.held or pick.target
        if held_ok:
            transfer, t_transfer = s.execute("place", with_target(parts.transfer, mine))
            exe.append(transfer)
            # verified again before opening: an object that slipped out on the way is not placed
            still = transfer.ok and transfer.completed and transfer.held == pick.held
            release, t_release = s.execute("place", with_target(parts.release, mine))
            exe.append(release)
            times = times.model_copy(update={"place_s": t_transfer + t_release})
            if not still:
                result = "dropped" if transfer.ok and transfer.completed else "execute_failed"
                reason = (f"{pick.held} not held over the drop-off (held: {transfer.held})"
                          if result == "dropped" else (transfer.reason or "transfer not completed"))
            else:
                result = "picked" if release.ok and release.completed else "execute_failed"
                reason = "" if result == "picked" else (release.reason or "place not completed")
        else:
            result = "execute_failed" if not pick.ok else "not_held"
            reason = pick.reason or (f"held {pick.held}, lifted {pick.lifted_m * 1e3:.0f} mm"
                                     if pick.held else "nothing between the fingers after closing")
            # back off to the waiting posture through the rest of the plan (opens and retreats)
            for part in (parts.transfer, parts.release):
                back, _ = s.execute("place", with_target(part, mine))
                exe.append(back)
                if not back.ok:
                    break
        failures[key] = 0 if result == "picked" else attempt
        if result == "picked":
            s.prior = [d for d in s.prior if d is not det]
        s.picks.append(record(s.cycle, attempt, oid, det, times, result, reason, grasps, plan, exe))
        s.emit("pick_result", ok=result == "picked", pick=s.picks[-1])
        return result == "picked"  # after any execution the pile may have moved: measure again
    # nothing could be picked: roll a cylinder hemmed in by a neighbour away from it (then measure again)
    for oid, det, times, attempt in hemmed:
        if nudge_target(s, oid, det, objs, cloud, bin_spec, times, attempt, from_neighbour=True):
            break
    return False
