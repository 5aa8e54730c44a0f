"""A cell session: the bus calls of the paper's phases (measure, recognise, grasp, path, execute), each timed
and reported as a ``phase`` event, with the session's state (the arm's configuration, the picks so far, the
last detections as the next recognition's prior). ``services.cell.loop`` runs the loop on it and
``services.cell.recover`` its recovery moves."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from common.messages.cell import CellEvent, PickRecord, RunRequest
from common.messages.grasp import GraspObject, GraspOptions, GraspReply, GraspRequest
from common.messages.path import PathGrasp, PathObject, PathReply, PathRequest
from common.messages.recognition import Detection, RecognizeReply, RecognizeRequest, Scan
from common.messages.sim import ClearStopReply, ClearStopRequest, ExecuteReply, ScanReply, ScanRequest
from services.cell.calls import ResilientCaller
from services.cell.config import CellConfig

__all__ = ["Session", "named_objects", "scans_of", "workspace"]


def scans_of(reply: ScanReply) -> list[Scan]:
    """The reply's points split into one ``Scan`` per view."""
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


def named_objects(dets: list[Detection]) -> list[tuple[str, Detection]]:
    """(object id, detection) pairs: the ids the planners and the records use."""
    return [(f"obj{i}", d) for i, d in enumerate(dets)]


class Session:
    """The state of one ``cell/run`` session and its calls to the services."""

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
        self.remaining = 0  # detections at the last scan
        self.measured = False  # a scan was recognised at least once
        self._catalogue = None

    @property
    def model_ids(self) -> tuple[str, ...]:
        """The parts recognition looks for: the request's, else the configured ones."""
        return tuple(self.req.model_ids) if self.req.model_ids else tuple(self.cfg.model_ids)

    @property
    def catalogue(self):
        if self._catalogue is None:
            from common.parts import load_catalogue

            self._catalogue = load_catalogue(self.cfg.catalogue)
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
        req = RecognizeRequest(scans=scans_of(scan), model_ids=list(self.model_ids), crop_min_m=lo, crop_max_m=hi,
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
        if out.ok or out.stopped:
            self.q_now = tuple(out.q_final_rad)
        return out, dt

    def clear_stop(self, why: str) -> None:
        """Clear the hardware's protective stop before a recovery move (a stop holds until the cell clears it:
        every motion is refused meanwhile)."""
        rep = self.calls.call("sim/clear_stop", ClearStopRequest(reason=why), ClearStopReply,
                              self.cfg.timeouts.execute_s)
        if rep.cleared:
            self.emit("protective_stop", ok=True, message=f"cleared ({why}): {rep.stop_reason}")
