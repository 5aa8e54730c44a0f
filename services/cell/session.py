"""A cell session: the bus calls of the paper's phases (measure, recognise, grasp, path, execute), each timed
and reported as a ``phase`` event, with the session's state (the arm's configuration, the picks so far, the
last detections as the next recognition's prior). ``services.cell.loop`` runs the loop on it and
``services.cell.recover`` its recovery moves."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from common.messages.base import Pose
from common.messages.cell import CellEvent, PickRecord, RunRequest
from common.messages.grasp import GraspObject, GraspOptions, GraspReply, GraspRequest
from common.messages.path import PathGrasp, PathObject, PathReply, PathRequest
from common.messages.recognition import Detection, RecognizeReply, RecognizeRequest, Scan
from common.messages.sim import ClearStopReply, ClearStopRequest, ExecuteReply, ScanReply, ScanRequest
from services.cell.calls import ResilientCaller
from services.cell.config import CellConfig
from services.cell.cycle import CycleClock
from services.cell.rescan import (
    Changed,
    cell_boxes,
    cells_box,
    changed_cells,
    lines_through,
    merge_views,
    outside,
    part_points,
    region_box,
)

__all__ = ["Measured", "Session", "named_objects", "place_pose", "scans_of", "workspace"]


class Measured(NamedTuple):
    """A measurement: the kept views (``Scan`` each), all their points (N, 3) [m] and the re-scan's changed
    cells (-1: a full scan)."""

    ok: bool
    reason: str
    views: list[Scan]
    points: np.ndarray
    changed_cells: int
    boxes: list = []  # where the pile changed ((min xyz), (max xyz)) [m]; empty: everywhere
    # a re-scan's grid cells (K, 2) where the pile changed beyond the picked parts' footprint (what was under
    # them is no change to a plan made ahead around it: that plan kept clear of the picked part)
    cells: np.ndarray | None = None
    more_views: int = 0  # views a re-scan swept again where a neighbour moved (the arm is elsewhere after it)

# the hand pointing down as at the waiting posture (Z_E = -z, X_E = -y, Y_E = -x of base)
_R_DOWN = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def place_pose(dropoff, clearance_m: float) -> Pose | None:
    """The TCP pose to release over a drop-off box: above its centre, ``clearance_m`` [m] over its walls, the
    hand pointing down; None without a box (the path service's configured place)."""
    if dropoff is None:
        return None
    T = np.eye(4)
    T[:3, :3] = _R_DOWN
    T[:3, 3] = (*dropoff.center_xy_m, dropoff.wall_height_m + clearance_m)
    return Pose.from_matrix(T)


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


def _cropped(views: list[Scan], lo, hi) -> list[Scan]:
    """The views' points inside the box ``lo``..``hi`` [m] (what recognition crops to anyway): the rest of the
    table, ~2/3 of a scan, is not sent (68k points a request on a 14-part pile, 1.6 MB)."""
    out = []
    for v in views:
        pts = np.asarray(v.points)
        inside = np.all((pts >= np.asarray(lo)) & (pts <= np.asarray(hi)), axis=1)
        out.append(Scan(points=pts[inside], origins=np.asarray(v.origins)[inside]))
    return out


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
        self.ahead = None  # a plan made ahead for the next cycle (``services.cell.ahead.Ahead``)
        self.changed_at: list[Detection] = []  # what the last cycle picked (where the pile changed)
        self.views: dict[str, Scan] | None = None  # the kept cloud, a Scan a view by name (updated by re-scans)
        # each view's solved lines' joints [rad] (from a full scan): a re-scan sweeps a run of them, and a
        # pick's plan returns to where its re-scan starts (the next plan starts where it ends)
        self.solved: dict[str, np.ndarray] = {}
        self.nudges: dict[str, int] = {}  # model, wall and place along it -> nudges done
        self.remaining = 0  # detections at the last scan
        self.measured = False  # a scan was recognised at least once
        self._catalogue = None
        self.clock = CycleClock()  # the current cycle's robot time by phase and compute
        self.cycle_times: list = []  # CycleTimes, one a closed cycle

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
        if phase in ("recognize", "grasp", "path"):
            self.clock.compute_s += dt
        ok = getattr(out, "ok", True)
        self.emit("phase", phase=phase, duration_s=dt, ok=ok, message=getattr(out, "reason", ""))
        return out, dt

    # -- the phases ------------------------------------------------------------------------------------
    def scan(self, changed_at: list[Detection] = ()) -> tuple[Measured, float]:
        """Measure: every configured view (the first time, and whenever ``changed_at`` is empty), else the
        re-scan: ``rescan_view``'s lines over the picked parts of ``changed_at`` swept again and merged into
        the kept views where the pile changed (the picked parts, and wherever the sweep disagrees with the
        kept cloud); where it changed beyond the picked parts' footprint (a neighbour moved), every view's
        lines over there are swept again too, so the planners see the neighbour's sides as well as its top.
        The sweeps are arm motions; their robot time goes to the cycle's clock."""
        cfg = self.cfg
        lines = self.rescan_lines(changed_at) if self.views is not None and cfg.rescan_view in self.views else None
        if lines is None:
            out, dt = self._sweep(ScanRequest(viewpoints=cfg.viewpoints, mode=cfg.scan_mode))
            if not out.ok:
                return Measured(False, out.reason, [], np.zeros((0, 3), np.float32), 0), dt
            self.views = dict(zip(out.view_names, scans_of(out), strict=True))
            ends = np.cumsum((0, *out.solved_counts))
            self.solved = {v: np.asarray(out.solved_q_rad[a:b], dtype=float)
                           for v, a, b in zip(out.view_names, ends[:-1], ends[1:], strict=False)}
            return self._measured(-1, [], None), dt
        # the arm stays at the sweep's end: the next plan starts there
        out, dt = self._sweep(ScanRequest(viewpoints=(cfg.rescan_view,), mode=cfg.scan_mode, return_to_start=False,
                                          lines=(lines,)))
        if not out.ok:
            return Measured(False, out.reason, [], np.zeros((0, 3), np.float32), 0), dt
        parts = [(self.catalogue.get(d.model_id), d.T_base_object.to_matrix()) for d in changed_at]
        changed = self._merge({cfg.rescan_view: Scan(points=out.points, origins=out.origins)},
                              [np.asarray(d.T_base_object.position_m)[:2] for d in changed_at], parts)
        cells, search, more = changed.cells, changed.search, 0
        lo, hi = region_box(parts, cfg.rescan_region_margin_m, cfg.table_z_m)
        # a neighbour moved: enough disagreeing cells (not grown: a lone noisy cell grows to 9) off the walls
        moved = self._off_walls(outside(changed.hit, lo, hi))
        if cfg.rescan_neighbours and len(moved) >= cfg.rescan_neighbour_cells:
            box = cells_box(moved, cfg.rescan_neighbour_margin_m, cfg.table_z_m, hi[2] + cfg.rescan_neighbour_margin_m)
            # the other views: the up view has just seen the neighbour's top
            runs = {v: lines_through(self.solved[v], *box) for v in cfg.viewpoints
                    if v in self.solved and v != cfg.rescan_view}
            runs = {v: r for v, r in runs.items() if r is not None}
            if runs:
                out2, dt2 = self._sweep(ScanRequest(viewpoints=tuple(runs), mode=cfg.scan_mode, return_to_start=False,
                                                    lines=tuple(runs.values())))
                dt += dt2
                if not out2.ok:
                    return Measured(False, out2.reason, [], np.zeros((0, 3), np.float32), 0), dt
                again = self._merge(dict(zip(out2.view_names, scans_of(out2), strict=True)), [], [])
                cells, search = np.unique(np.vstack([cells, again.cells]), axis=0), np.unique(
                    np.vstack([search, again.search, moved]), axis=0)
                moved = np.unique(np.vstack([moved, again.cells]), axis=0)
                more = len(runs)
        return self._measured(len(cells), cell_boxes(search, cfg.table_z_m, cfg.workspace_max_m[2]), moved,
                              more), dt

    def _off_walls(self, cells: np.ndarray, cell_m: float = 0.02) -> np.ndarray:
        """The grid cells whose centre lies inside the scene's bin at least ``rescan_wall_margin_m`` from its
        walls (a wall's edge is seen differently from every line: no neighbour moved there); all without a bin."""
        b = self.req.scene.bin if self.req.scene is not None else None
        if b is None or not len(cells):
            return cells
        half = np.asarray(b.inner_size_xy_m) / 2 - self.cfg.rescan_wall_margin_m
        c = (np.asarray(cells, dtype=float) + 0.5) * cell_m - np.asarray(b.center_xy_m)
        return cells[np.all(np.abs(c) <= half, axis=1)]

    def _sweep(self, req: ScanRequest) -> tuple[ScanReply, float]:
        out, dt = self.timed("scan", lambda: self.calls.call("sim/scan", req, ScanReply, self.cfg.timeouts.scan_s))
        self.clock.add(out.duration_s, [("scan", 0.0)])
        if out.ok and out.q_final_rad is not None:
            self.q_now = tuple(out.q_final_rad)
        return out, dt

    def _merge(self, new: dict[str, Scan], picked_xy: list[np.ndarray], parts) -> Changed:
        """Merge re-scanned views into the kept ones (``services.cell.rescan``); where it changed (the up view
        looks down: where it sees lower than before, something left)."""
        cfg = self.cfg
        drop = (lambda p: np.any([part_points(p, m, T, cfg.rescan_part_margin_m) for m, T in parts], axis=0)) \
            if parts else None
        kept = np.vstack([np.asarray(v.points) for v in self.views.values()])
        if drop is not None:  # the picked parts left: known, not a change to find
            kept = kept[~drop(kept)]
        pts = np.vstack([np.asarray(v.points) for v in new.values()])
        changed = changed_cells(kept, pts, picked_xy, cfg.rescan_radius_m, cfg.rescan_tol_m,
                                z_min_m=cfg.table_z_m + cfg.table_band_m, from_above=tuple(new) == (cfg.rescan_view,))
        self.views = merge_views(self.views, new, changed.cells, drop=drop)
        return changed

    def _measured(self, n_cells: int, boxes: list, cells: np.ndarray | None, more: int = 0) -> Measured:
        views = list(self.views.values())
        pts = np.vstack([np.asarray(v.points) for v in views]) if views else np.zeros((0, 3), np.float32)
        return Measured(True, "", views, pts, n_cells, boxes, cells, more)

    def rescan_lines(self, changed_at: list[Detection]) -> tuple[int, int] | None:
        """The first and last line of the re-scan after picking ``changed_at``: those of ``rescan_view`` over
        the parts' footprints (``rescan_region``; every line without it, or if none passes over them); None:
        no re-scan (off, nothing picked, or no full scan yet)."""
        cfg = self.cfg
        q = self.solved.get(cfg.rescan_view)
        if not cfg.rescan or q is None or not len(q) or not changed_at:
            return None
        every = (0, len(q) - 1)
        if not cfg.rescan_region:
            return every
        lo, hi = region_box([(self.catalogue.get(d.model_id), d.T_base_object.to_matrix()) for d in changed_at],
                            cfg.rescan_region_margin_m, cfg.table_z_m)
        return lines_through(q, lo, hi) or every

    def under_rescan(self, det: Detection, picked: Detection) -> bool:
        """Does the re-scan after picking ``picked`` sweep every line over ``det``'s footprint (a change around
        it would be seen)?"""
        run, q = self.rescan_lines([picked]), self.solved.get(self.cfg.rescan_view)
        if run is None or q is None or not self.cfg.rescan_region:
            return run is not None
        lo, hi = region_box([(self.catalogue.get(det.model_id), det.T_base_object.to_matrix())],
                            self.cfg.rescan_region_margin_m, self.cfg.table_z_m)
        mine = lines_through(q, lo, hi)
        return mine is not None and min(run) <= min(mine) and max(mine) <= max(run)

    def rescan_ends(self, det: Detection) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """Where the re-scan after picking ``det`` starts and ends [rad] (None: no re-scan)."""
        lines = self.rescan_lines([det])
        if lines is None:
            return None
        q = self.solved[self.cfg.rescan_view]
        return tuple(float(x) for x in q[lines[0]]), tuple(float(x) for x in q[lines[1]])

    def recognize(self, scan: Measured, bin_spec) -> tuple[RecognizeReply, float]:
        lo, hi = workspace(self.cfg, bin_spec)
        # the paper re-recognises after every pick; what was seen last time (less what was picked) seeds it
        req = RecognizeRequest(scans=_cropped(scan.views, lo, hi), model_ids=list(self.model_ids), crop_min_m=lo,
                               crop_max_m=hi,
                               prior=self.prior, confirm_prior=self.cfg.confirm_prior, search_boxes_m=scan.boxes)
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

    def path(self, target: str, objs, cloud: np.ndarray, grasps: GraspReply, bin_spec,
             q_current: tuple[float, ...] | None = None, q_return: tuple[float, ...] | None = None
             ) -> tuple[PathReply, float]:
        """Plan the pick from ``q_current`` (None: where the arm is), returning to ``q_return`` (None: the
        path service's waiting posture)."""
        pg = [PathGrasp(T_base_tcp=g.T_base_hand, approach_dir=g.approach_dir,
                        pregrasp_distance_m=g.pre_grasp_distance_m, opening_m=g.opening_m,
                        object_width_m=g.object_width_m, pattern=g.pattern, q_rad=g.q_rad, branch=g.ik_branch,
                        phi_s_rad=g.phi_s_rad)
              for g in grasps.grasps[:self.cfg.grasps_to_try]]
        drop = self.req.scene.dropoff if self.req.scene is not None else None
        req = PathRequest(grasps=pg, q_current_rad=q_current or self.q_now, cloud=cloud, target_id=target, bin=bin_spec,
                          dropoff=drop, T_base_place=place_pose(drop, self.cfg.place_clearance_m),
                          q_wait_rad=q_return,
                          objects=[PathObject(object_id=i, model_id=d.model_id, T_base_object=d.T_base_object)
                                   for i, d in objs])
        return self.timed("path", lambda: self.calls.call("path/plan", req, PathReply, self.cfg.timeouts.path_s))

    def execute(self, phase: str, req, robot_phases: list[tuple[str, float]] | None = None,
                settle_s: float | None = None) -> tuple[ExecuteReply, float]:
        """Execute ``req`` (``settle_s``: replace its settling [s]); its robot time goes to ``robot_phases``
        [(phase, planned s)] (None: all to ``phase``)."""
        if settle_s is not None:
            req = req.model_copy(update={"settle_s": settle_s})
        out, dt = self.timed(phase, lambda: self.calls.call("sim/execute", req, ExecuteReply,
                                                            self.cfg.timeouts.execute_s))
        self.clock.add(out.duration_s, robot_phases or [(phase, 0.0)])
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
