"""Messages of the cell, the only orchestrator: ``binpick/cell/run`` and the ``binpick/cell/event`` stream.

One session loads a scene and repeats the paper's loop (Fig. 2) — measure, recognise, choose the target,
grasp, path, execute the pick, verify it is held and lifted, place — until recognition finds nothing.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Message, Part, Pose, Reply, Request
from common.messages.sim import SceneSpec

__all__ = ["CellEvent", "PhaseTimes", "PickRecord", "RunReply", "RunRequest"]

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
        """scan + recognize + grasp + path: the per-pick compute the benchmarks report."""
        return self.scan_s + self.recognize_s + self.grasp_s + self.path_s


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
