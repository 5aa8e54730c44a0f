"""The paper's loop (Fig. 2), the cell's only job: measure -> recognise -> choose the target -> grasp -> path
-> execute the pick -> verify held and lifted -> place -> measure again, until recognition finds nothing.

Every call has a timeout; a service that vanished is waited for (the supervisor restarts it) and the call
retried; a bounded number of attempts per object and per session, and of cycles without progress, ends the
session with a reason. The ground truth is never read here, only what the hardware reports.
"""

from __future__ import annotations

import itertools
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
    ExecuteRequest,
    GripperEvent,
    ResetReply,
    ResetRequest,
    ScanReply,
    ScanRequest,
)
from common.robot import Q_WAIT
from common.se3 import rpy_deg_from_matrix
from services.cell.calls import ResilientCaller, ServiceLost
from services.cell.choose import order_targets
from services.cell.config import CellConfig
from services.cell.nudge import nudge_move, plan_nudge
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


def _record(cycle: int, attempt: int, oid: str, det: Detection, times: PhaseTimes, result: str, reason: str = "",
            grasps: GraspReply | None = None, plan: PathReply | None = None, exe: list[ExecuteReply] = (),
            ) -> PickRecord:
    T = det.T_base_object.to_matrix()
    g = grasps.grasps[plan.grasp_index] if grasps and plan and plan.ok and plan.grasp_index >= 0 else None
    last = exe[0] if exe else None
    # the hardware names what the hand touched, less the target it matched from the detected pose; touching the
    # object it ends up holding is the grasp itself
    mine = {x for e in exe for x in (e.held, e.target) if x is not None}
    contacts = tuple(f"{c.robot_part}~{c.other}" for e in exe for c in e.contacts if c.other not in mine)
    return PickRecord(
        cycle=cycle, attempt=attempt, object_id=oid, model_id=det.model_id, T_base_object=det.T_base_object,
        xyz_mm=tuple(float(x) for x in T[:3, 3] * 1e3), rpy_deg=tuple(float(a) for a in rpy_deg_from_matrix(T[:3, :3])),
        e_mm=det.e_mm, pattern=g.pattern if g else "", phi_s_rad=plan.phi_s_rad if plan and plan.ok else 0.0,
        planner=plan.planner if plan and plan.ok else "", times=times, result=result, reason=reason,
        held=last.held if last else None, lifted_m=last.lifted_m if last else 0.0, contacts=contacts)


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
            s.picks.append(_record(s.cycle, attempt, oid, det, times, "no_grasp", grasps.reason))
            s.emit("pick_result", ok=False, pick=s.picks[-1])
            if grasps.rejected.get("bin_wall", 0) and _nudge(s, oid, det, objs, cloud, bin_spec, times, attempt):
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
            s.picks.append(_record(s.cycle, attempt, oid, det, times, "no_path", plan.reason, grasps, plan))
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
        s.picks.append(_record(s.cycle, attempt, oid, det, times, result, reason, grasps, plan, exe))
        s.emit("pick_result", ok=result == "picked", pick=s.picks[-1])
        return result == "picked"  # after any execution the pile may have moved: measure again
    # nothing could be picked: roll a cylinder hemmed in by a neighbour away from it (then measure again)
    for oid, det, times, attempt in hemmed:
        if _nudge(s, oid, det, objs, cloud, bin_spec, times, attempt, from_neighbour=True):
            break
    return False


def _nudge(s: _Session, oid: str, det: Detection, objs, cloud: np.ndarray, bin_spec, times: PhaseTimes,
           attempt: int, from_neighbour: bool = False) -> bool:
    """No grasp because of a bin wall (``from_neighbour``: of a neighbour lying beside it): roll the object away
    from it with the closed hand, if it is a kind the config allows, the budget is not used up and the move is
    clear (``services.cell.nudge``). True if the hardware moved (re-scan)."""
    nc = s.cfg.nudge
    if not nc.enabled or bin_spec is None or sum(s.nudges.values()) >= nc.per_session:
        return False
    if from_neighbour and not nc.from_neighbours:
        return False
    model = s.catalogue.get(det.model_id)
    T = det.T_base_object.to_matrix()
    others = [(i, s.catalogue.get(d.model_id), d.T_base_object.to_matrix()) for i, d in objs if i != oid]
    plan = plan_nudge(model, T, bin_spec, max_gap_m=nc.max_gap_m, target_gap_m=nc.target_gap_m,
                      press_m=nc.press_m, table_z_m=s.cfg.table_z_m, neighbours=others if from_neighbour else None)
    if plan is None or plan.kind not in nc.kinds:
        return False
    along = np.array([-plan.away_xy[1], plan.away_xy[0]]) @ T[:2, 3]
    nkey = f"{det.model_id}@{'neighbour' if from_neighbour else plan.wall}:{round(along / 0.05)}"
    if s.nudges.get(nkey, 0) >= nc.per_object:
        return False
    t0 = time.perf_counter()
    move = nudge_move(plan, model, T, others, cloud, bin_spec, np.asarray(s.q_now), Q_WAIT, s.cfg.table_z_m)
    t_plan = time.perf_counter() - t0
    where = f"{plan.gap_m * 1e3:.0f} mm from " + (plan.wall if from_neighbour else f"the {plan.wall} wall")
    what = f"{oid} {det.model_id} {where}"
    if move.reason:
        s.emit("nudge", ok=False, duration_s=t_plan, message=f"{what}: no nudge, {move.reason}")
        return False
    s.nudges[nkey] = s.nudges.get(nkey, 0) + 1
    req = ExecuteRequest(times_s=tuple(float(x) for x in move.times_s), q_rad=move.q_rad.astype(np.float32),
                         gripper=(GripperEvent(time_s=0.0, command="close"),), target_pose=det.T_base_object)
    exe, t_exe = s.execute("nudge", req)
    done = exe.ok and exe.completed
    s.emit("nudge", ok=done, duration_s=t_plan + t_exe,
           message=f"{what}: {plan.kind} away from it along {np.round(plan.away_xy, 2).tolist()}, "
           f"{'done' if done else exe.reason or 'not completed'}")
    if not done and exe.duration_s > 0:  # a protective stop: the arm is where it stopped; back out upwards
        _back_out(s, np.asarray(exe.q_final_rad, dtype=float))
    rec = _record(s.cycle, attempt, oid, det, times.model_copy(update={"pick_s": t_exe}), "nudged",
                  f"{plan.kind} {where}"
                  + ("" if exe.ok and exe.completed else f": {exe.reason or 'not completed'}"), exe=[exe])
    s.picks.append(rec)
    s.emit("pick_result", ok=False, pick=rec)
    return True


def _back_out(s: _Session, q: np.ndarray) -> None:
    """From a stop near the pile: the TCP straight up 80 mm, then to the waiting posture (unchecked: the way
    the hand came in)."""
    from common.kinematics import tcp_pose
    from services.cell.nudge import ik_near

    s.q_now = tuple(float(x) for x in q)
    T = tcp_pose(q)
    T[2, 3] += 0.08
    q_up = ik_near(T, q)
    qs = [q] + ([q_up] if q_up is not None else []) + [np.asarray(Q_WAIT, dtype=float)]
    dt = [max(1.0, float(np.abs(b - a).max()) / 0.5) for a, b in itertools.pairwise(qs)]
    req = ExecuteRequest(times_s=tuple(float(x) for x in np.concatenate([[0.0], np.cumsum(dt)])),
                         q_rad=np.array(qs, dtype=np.float32), gripper=(GripperEvent(time_s=0.0, command="open"),))
    s.execute("nudge", req)
