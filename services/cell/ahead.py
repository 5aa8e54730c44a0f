"""Planning a target, and planning the next one while the arm moves (compute hidden behind motion).

While the arm picks, transfers and releases one target, the cell plans the next from the same recognition in
a background thread: a target far enough from the one being picked that its removal cannot disturb it
(``CellConfig.ahead_clearance_m``), from the posture the re-scan ends at (where the next plan starts). After
the re-scan, that plan is executed at once if the pile did not change around its target; recognition of the
re-scan and the plan after it then run in the background during that pick in turn. A plan is made against the
cloud and objects as they were (the part being picked still among them: only more conservative). The compute
that ran while the arm moved is hidden, up to the robot time of the motion it overlapped (``CycleClock``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from common.errors import RemoteError
from common.messages.cell import PhaseTimes
from common.messages.grasp import GraspReply
from common.messages.path import PathReply
from common.messages.recognition import Detection
from services.cell.choose import order_targets
from services.cell.session import Session, named_objects

__all__ = ["Ahead", "Background", "Planned", "near_change", "plan_ahead", "plan_target"]

log = logging.getLogger(__name__)


class Planned(NamedTuple):
    """The planners' answers for one target: its grasps and the path (None: refused before planning)."""

    grasps: GraspReply
    plan: PathReply | None
    times: PhaseTimes


class Ahead(NamedTuple):
    """A plan made ahead: the target's id and detection, the objects it was planned among, the answers."""

    oid: str
    det: Detection
    objs: list
    planned: Planned


def plan_target(s: Session, oid: str, objs, cloud: np.ndarray, bin_spec, times: PhaseTimes,
                q_current: tuple[float, ...] | None = None) -> Planned:
    """Phase 3 (grasp: the axis, the five patterns, the hand model) and phase 4 (path: IK branches, phi_s,
    sub-targets) for one target, from ``q_current`` (None: where the arm is); a service's error reply is a
    refusal like any other."""
    try:
        grasps, t_g = s.grasp(oid, objs, cloud, bin_spec)
    except RemoteError as exc:
        grasps, t_g = GraspReply(ok=False, reason=f"grasp service error: {exc}"), 0.0
    times = times.model_copy(update={"grasp_s": t_g})
    if not grasps.ok or not grasps.grasps:
        return Planned(grasps, None, times)
    try:
        ends = s.rescan_ends(dict(objs)[oid])  # the plan returns to where the re-scan after it starts
        plan, t_p = s.path(oid, objs, cloud, grasps, bin_spec, q_current, ends[0] if ends else None)
    except RemoteError as exc:
        plan, t_p = PathReply(ok=False, reason=f"path service error: {exc}"), 0.0
    return Planned(grasps, plan, times.model_copy(update={"path_s": t_p}))


def _xy(d: Detection) -> np.ndarray:
    return np.asarray(d.T_base_object.position_m, dtype=float)[:2]


def plan_ahead(s: Session, dets: list[Detection], cloud: np.ndarray, bin_spec, busy: Detection,
               skip: Callable[[Detection], bool], times: PhaseTimes) -> Ahead | None:
    """The first target in the cell's order at least ``ahead_clearance_m`` from ``busy`` (the one being
    picked) and not ``skip``-ped (failed before) with a free plan from the re-scan's end, or None (up to
    ``ahead_tries`` targets planned; their refusals are not attempts: the loop plans them again in turn)."""
    cfg = s.cfg
    ends = s.rescan_ends(busy)  # the plan starts where the re-scan after ``busy``'s pick ends
    if ends is None:
        return None
    objs = named_objects(dets)
    order = order_targets(dets, cfg.target_policy, cfg.upper_tolerance_m)
    # far enough that the pick cannot disturb it, or under the lines the re-scan sweeps again (a disturbance
    # would be seen there and void the plan)
    far = [i for i in order if not skip(dets[i]) and (
        (d := float(np.linalg.norm(_xy(dets[i]) - _xy(busy)))) >= cfg.ahead_clearance_m
        or (d >= cfg.ahead_min_m and s.under_rescan(dets[i], busy)))]
    for i in far[:cfg.ahead_tries]:
        oid, det = objs[i]
        planned = plan_target(s, oid, objs, cloud, bin_spec, times, ends[1])
        if planned.plan is not None and planned.plan.ok:
            return Ahead(oid, det, objs, planned)
    log.info("no plan ahead: %d of %d targets at least %.2f m from the one being picked or under its re-scan, %d "
             "planned", len(far), len(order), cfg.ahead_clearance_m, min(len(far), cfg.ahead_tries))
    return None


def near_change(det: Detection, cells: np.ndarray, radius_m: float, cell_m: float = 0.02) -> bool:
    """Did the pile change within ``radius_m`` [m] of the detection (any of the changed grid ``cells``)?"""
    if not len(cells):
        return False
    centres = (np.asarray(cells, dtype=float) + 0.5) * cell_m
    return bool((np.linalg.norm(centres - _xy(det), axis=1) < radius_m + cell_m).any())


class Background:
    """``fn()`` in a thread, started at once; ``join()`` returns its result (or raises its exception), and
    ``wall_s`` is how long it ran [s]."""

    def __init__(self, fn: Callable[[], Any]):
        self._out: Any = None
        self._exc: BaseException | None = None
        self.wall_s = 0.0

        def run() -> None:
            t0 = time.perf_counter()
            try:
                self._out = fn()
            except BaseException as exc:  # handed to the joining thread
                self._exc = exc
            self.wall_s = time.perf_counter() - t0

        self._thread = threading.Thread(target=run, name="cell-ahead", daemon=True)
        self._thread.start()

    def join(self) -> Any:
        self._thread.join()
        if self._exc is not None:
            raise self._exc
        return self._out
