"""Cell configuration: the loop's policies, bounds and timeouts."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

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
    scan_mode: Literal["physics", "placed"] = Field("physics", description="physics: the sweeps are arm motions "
                                                   "in robot time (as on a real cell); placed: the arm is set at "
                                                   "each line and no robot time passes (the paper's experiment)")
    rescan: bool = Field(False, description="after a pick, sweep again only the lines of ``rescan_view`` over the "
                         "picked part (``rescan_region``) and update the cloud only where it changed, every view "
                         "again where a neighbour moved (``services.cell.rescan``); every view first, and after "
                         "anything but a clean pick. False (the default until it touches no neighbour: 1-2 "
                         "contacts on some 14-part piles, docs/THROUGHPUT.md): every view every cycle (4 sweeps, "
                         "~13 s)")
    confirm_prior: bool = Field(True, description="recognition keeps the poses of last cycle's parts that did "
                                "not move, confirmed by their Eq. 2 error, and fits only the others")
    rescan_view: str = Field("up", description="the view swept again after a pick (one of ``viewpoints``): "
                             "its new points replace its old ones, so a surface it did not see before is a change")
    rescan_region: bool = Field(True, description="the re-scan sweeps only the lines of its view that pass over "
                                "the picked part's footprint (``rescan_region_margin_m`` around it); the view's "
                                "other points are kept")
    rescan_region_margin_m: float = Field(0.03, ge=0.0, le=0.5, description="the re-scanned region reaches this "
                                          "far beyond the picked part's box [m]")
    rescan_neighbours: bool = Field(True, description="where the re-scan finds the pile changed beyond the picked "
                                    "part's footprint (a neighbour moved), every view's lines over there are swept "
                                    "again: only the up view's points of a moved part lack its sides, and a finger "
                                    "grazed such a neighbour (docs/THROUGHPUT.md)")
    rescan_neighbour_cells: int = Field(4, ge=1, le=100, description="changed grid cells (20 mm) beyond the "
                                        "footprint that count as a neighbour moved (a part's top is ~20)")
    rescan_neighbour_margin_m: float = Field(0.03, ge=0.0, le=0.3, description="the region swept again reaches "
                                             "this far beyond the changed cells (the rest of a moved part) [m]")
    rescan_wall_margin_m: float = Field(0.03, ge=0.0, le=0.2, description="changed cells this close to the "
                                        "bin's walls are not taken for a neighbour that moved [m]")
    rescan_radius_m: float = Field(0.10, gt=0.0, le=1.0, description="new parts are searched for within this of "
                                   "where the picked part lay (what it covered), and where the pile changed [m]")
    rescan_tol_m: float = Field(0.012, gt=0.0, le=0.1, description="changed: where the new sweep sees a surface "
                                "farther than this from every kept view's points (4 sigma of the range noise) [m]")
    rescan_part_margin_m: float = Field(0.01, ge=0.0, le=0.05, description="the kept views lose their points "
                                        "within this of the picked part [m]")
    ahead: bool = Field(True, description="plan the next target while the arm picks, transfers and releases "
                        "this one, and after the re-scan pick it at once while recognition runs "
                        "(``services.cell.ahead``)")
    ahead_clearance_m: float = Field(0.20, ge=0.0, le=1.0, description="a target planned ahead lies at least "
                                     "this far from the one being picked (its removal cannot disturb it) [m]")
    ahead_min_m: float = Field(0.06, ge=0.0, le=1.0, description="a target closer than ``ahead_clearance_m`` "
                               "is planned ahead if it lies under the lines the re-scan sweeps again (a change "
                               "around it is seen) and at least this far from the one being picked [m]")
    ahead_radius_m: float = Field(0.10, ge=0.0, le=1.0, description="a plan made ahead is used only if the "
                                  "re-scan found no change within this of its target [m]")
    ahead_tries: int = Field(2, ge=1, le=10, description="targets planned ahead at most, in the cell's order")
    place_clearance_m: float = Field(0.25, ge=0.05, le=1.0, description="the TCP releases this high over the "
                                     "scene's drop-off box's walls, above its centre, the hand down [m] (the "
                                     "heap in the box grows: at 0.15 m the fingers touched it after 7-9 objects)")
    settle_s: float = Field(0.1, ge=0.0, le=5.0, description="the hardware's settling after a pick, transfer "
                            "or release part's last waypoint [s] (robot time)")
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

    @model_validator(mode="after")
    def _rescan_view(self) -> CellConfig:
        if self.rescan and self.rescan_view not in self.viewpoints:
            raise ValueError(f"rescan_view '{self.rescan_view}' is not one of the viewpoints "
                             f"{list(self.viewpoints)}")
        return self

