"""Cell configuration: the loop's policies, bounds and timeouts."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["CellConfig", "NudgeConfig", "Timeouts"]


class Timeouts(BaseModel):
    """Per-call timeouts [s]: every call has one, so the cell never hangs."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    reset_s: float = Field(60.0, gt=0)
    scan_s: float = Field(60.0, gt=0)
    recognize_s: float = Field(60.0, gt=0)
    grasp_s: float = Field(30.0, gt=0)
    path_s: float = Field(30.0, gt=0)
    execute_s: float = Field(300.0, gt=0)
    service_return_s: float = Field(60.0, gt=0, description="how long to wait for a vanished service's "
                                    "liveliness token (the supervisor restarts it) before giving up")


class NudgeConfig(BaseModel):
    """The recovery for an object without a grasp because of a bin wall or a neighbour beside it
    (``services.cell.nudge``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = True
    kinds: tuple[Literal["roll", "tip"], ...] = Field(("roll", "tip"), description="roll: a lying cylinder; tip: a "
                                                      "lying pillar tipped over its far edge")
    max_gap_m: float = Field(0.02, ge=0, description="nudge an object lying this close to a wall [m]")
    target_gap_m: float = Field(0.035, gt=0, description="the gap the move aims at (fingers are 12 mm) [m]")
    press_m: float = Field(0.004, ge=0, le=0.01, description="fingertips this far below the object's top [m]")
    from_neighbours: bool = Field(True, description="also roll a lying cylinder away from a neighbour lying "
                                  "beside it, when nothing in the cycle could be picked")
    per_object: int = Field(1, ge=0, le=3, description="nudges per object (by wall and place along it)")
    per_session: int = Field(6, ge=0, le=20, description="nudges per session")


class CellConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    viewpoints: tuple[str, ...] = Field(("front", "up", "left", "right"), description="the paper's 4 views")
    catalogue: str | None = Field(None, description="the parts catalogue the cell's planners and recognition "
                                  "use (a directory or JSON file, absolute; None: the built-in primitives)")
    model_ids: tuple[str, ...] = Field(("cylinder_r30_l150", "pillar_s40_l150"),
                                       description="catalogue models recognition looks for (a run request's "
                                       "model_ids replace them)")
    target_policy: Literal["upper_then_nearest", "nearest", "upper"] = Field(
        "upper_then_nearest", description="the paper: upper objects first, then the one nearest the robot")
    upper_tolerance_m: float = Field(0.02, ge=0, description="centres this close to the highest one count as "
                                     "'upper' [m]")
    attempts_per_object: int = Field(3, ge=1, le=10, description="executed attempts per object (next grasp "
                                     "candidate, then a re-scan); a target with no grasp or path is tried again "
                                     "only after something was picked or nudged")
    max_attempts: int = Field(60, ge=1, description="executed pick attempts per session")
    max_cycles: int = Field(60, ge=1, description="scan-recognise cycles per session")
    max_failed_cycles: int = Field(4, ge=1, description="consecutive cycles without a pick before stopping")
    grasps_to_try: int = Field(4, ge=1, le=50, description="ranked grasps handed to path planning")
    min_lift_m: float = Field(0.03, gt=0, description="a pick counts when the held object rose this much [m]")
    workspace_min_m: tuple[float, float, float] = Field((0.25, -0.32, -0.03), description="where objects can "
                                                        "be, lower corner [m], base frame, when the scene has no bin")
    workspace_max_m: tuple[float, float, float] = Field((0.85, 0.32, 0.45), description="upper corner [m]")
    bin_margin_m: float = Field(0.03, ge=0, description="a bin's crop box reaches this far beyond its walls [m]")
    table_z_m: float = Field(0.0, description="table top height in the base frame [m]")
    table_band_m: float = Field(0.012, ge=0, description="points below the table top plus this are the table "
                                "(4 sigma of the LRF's 3 mm noise); the planners get the cloud without them and "
                                "check the table as a plane [m]")
    stateful_services: tuple[str, ...] = Field(("sim",), description="services holding physical state: if one "
                                               "stops answering the session ends instead of retrying")
    call_retries: int = Field(3, ge=0, le=20, description="retries of a call whose service vanished")
    timeouts: Timeouts = Field(default_factory=Timeouts)
    nudge: NudgeConfig = Field(default_factory=NudgeConfig)
