"""Messages of the cell, the only orchestrator: ``binpick/cell/run`` and the ``binpick/cell/event`` stream.

One session loads a scene and repeats the paper's loop (Fig. 2) — measure, recognise, choose the target,
grasp, path, execute the pick, verify it is held and lifted, place — until recognition finds nothing.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Message, Part, Pose, Reply, Request
from common.messages.sim import SceneSpec

__all__ = ["ROBOT_PHASES", "CellEvent", "CycleTimes", "PhaseTimes", "PickRecord", "RunReply", "RunRequest"]

EventKind = Literal["session_start", "cycle_start", "phase", "target", "retry", "service_wait", "pick_result",
                    "nudge", "protective_stop", "cycle_end", "session_end"]
PhaseName = Literal["reset", "scan", "recognize", "grasp", "path", "pick", "place", "nudge"]


class PhaseTimes(Part):
    """Wall time of each phase of one cycle [s] (compute and calls; ``pick``/``place`` include physics)."""

    scan_s: float = 0.0
    recognize_s: float = 0.0
    grasp_s: float = 0.0
    path_s: float = 0.0
    pick_s: float = 0.0
    place_s: float = 0.0

    @property
    def compute_s(self) -> float:
        """recognize + grasp + path: the per-pick compute the benchmarks report (the scan is arm motion: its
        robot time is in ``CycleTimes``)."""
        return self.recognize_s + self.grasp_s + self.path_s


ROBOT_PHASES = ("scan", "approach", "close", "lift", "transfer", "release", "return", "nudge")


class CycleTimes(Part):
    """Robot time of one cycle by phase [s] (the hardware's clock: what the arm spent moving or dwelling) and
    the compute the arm stood still for. approach: to the pre-grasp and along the approach; close: the
    gripper's dwell; lift; transfer: to over the drop-off; release: the opening's dwell; return: the retreat and
    the way back; nudge: recovery moves. A failed attempt's back-off counts in the phases it runs through."""

    cycle: int = Field(ge=0)
    scan_s: float = Field(0.0, ge=0.0)
    approach_s: float = Field(0.0, ge=0.0)
    close_s: float = Field(0.0, ge=0.0)
    lift_s: float = Field(0.0, ge=0.0)
    transfer_s: float = Field(0.0, ge=0.0)
    release_s: float = Field(0.0, ge=0.0)
    return_s: float = Field(0.0, ge=0.0)
    nudge_s: float = Field(0.0, ge=0.0)
    compute_s: float = Field(0.0, ge=0.0, description="recognition, grasp and path wall time of the cycle [s]")
    compute_wait_s: float = Field(0.0, ge=0.0, description="the share of ``compute_s`` the arm stood still for "
                                  "(not hidden behind a motion) [s]")
    picked: bool = False

    @property
    def total_s(self) -> float:
        """The cycle's time as a cell would spend it: robot time plus the compute waited for [s]."""
        return sum(getattr(self, f"{k}_s") for k in ROBOT_PHASES) + self.compute_wait_s


class PickRecord(Part):
    """One attempt at one object, as the demo's table prints it."""

    cycle: int = Field(ge=0)
    attempt: int = Field(ge=1, description="attempt number on this object")
    object_id: str
    model_id: str
    T_base_object: Pose
    xyz_mm: tuple[float, float, float] = Field(description="position as in the paper's Table 1 [mm]")
    rpy_deg: tuple[float, float, float] = Field(description="theta_x, theta_y, theta_z as in Table 1 [deg]")
    e_mm: float = Field(description="the paper's error e (Eq. 1) of the fit [mm]")
    pattern: str = ""
    phi_s_rad: float = 0.0
    planner: str = ""
    times: PhaseTimes = Field(default_factory=PhaseTimes)
    result: Literal["picked", "no_grasp", "no_path", "not_held", "dropped", "execute_failed", "error", "nudged"] = \
        Field(description="'nudged': no grasp because of a bin wall (or a neighbour lying beside it), so the "
              "closed hand rolled the object away from it (not a pick attempt; its contacts count like any other)")
    reason: str = ""
    held: str | None = Field(None, description="what the hardware reports as held (sim object name)")
    lifted_m: float = 0.0
    contacts: tuple[str, ...] = Field((), description="contacts with anything but the target, 'part~other'")


class CellEvent(Message):
    """Progress of a session, for people watching and for the recording."""

    session: str
    kind: EventKind
    cycle: int = 0
    phase: PhaseName | None = None
    duration_s: float = 0.0
    ok: bool = True
    message: str = ""
    pick: PickRecord | None = None


class RunRequest(Request):
    """Clear one scene: reset the hardware to ``scene`` (None: the embedded paper scene) and pick until
    recognition finds nothing, an attempt budget runs out, or ``max_cycles`` is reached."""

    scene: SceneSpec | None = None
    session: str = Field("session", pattern=r"^[A-Za-z0-9_\-]+$")
    max_cycles: int | None = Field(None, ge=1, le=500, description="None: the cell's configured bound")
    model_ids: tuple[str, ...] | None = Field(None, description="the parts in the bin, which recognition looks for "
                                              "(catalogue ids); None: the cell's configured ones")
    reset: bool = Field(True, description="reset the hardware first (False: continue with what is there)")


class RunReply(Reply):
    """The session: every pick attempt, in order, and why it stopped."""

    session: str = ""
    picks: list[PickRecord] = Field(default_factory=list)
    picked: int = Field(0, ge=0, description="objects picked, verified held and lifted, and placed")
    attempts: int = Field(0, ge=0, description="pick attempts executed on the hardware")
    unplanned: int = Field(0, ge=0, description="targets the planners found no grasp or path for (nothing moved)")
    nudges: int = Field(0, ge=0, description="objects nudged away from a bin wall or a neighbour (not pick "
                        "attempts)")
    cycles: int = Field(0, ge=0)
    objects_in_scene: int = Field(0, ge=0, description="as the hardware reported at reset (evaluation only)")
    remaining_detected: int = Field(0, ge=0, description="detections at the last scan")
    contacts_non_target: int = Field(0, ge=0)
    stop_reason: str = ""
    wall_s: float = 0.0
    waits: list[str] = Field(default_factory=list, description="services the cell waited for, and how long")
    cycle_times: list[CycleTimes] = Field(default_factory=list, description="robot time by phase and the "
                                          "compute waited for, one entry a cycle")
