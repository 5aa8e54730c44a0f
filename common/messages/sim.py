"""Messages of the sim phase: the scene spec, reset, scan, execute, render, and the joint-state/truth streams.

Frames: every pose and point is in the robot base frame (MuJoCo world frame == robot base frame, z up, the
table top at ``TableSpec.top_z_m``). ``T_base_object`` maps model coordinates (centred, long axis on z) into
the base frame. Joint vectors are the six UR5e joints in order, radians.
"""

from __future__ import annotations

import itertools
import math
import re
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from common.messages.base import Float32Array, Message, Part, Pose, Reply, Request
from common.messages.limits import MAX_WAYPOINTS, JointsRad, joint_motion_problem, joint_range_problem
from common.robot import LRF as _LRF

_STEP_RAD = _LRF.fov_rad / (_LRF.n_rays - 1)  # the sensor's angular step [rad]
_WINDOW_RAYS_DEFAULT = 226  # steps in the default measurement window (~80 deg)

__all__ = [
    "BoxSpec",
    "ClearStopReply",
    "ClearStopRequest",
    "ContactReport",
    "ExecuteReply",
    "ExecuteRequest",
    "GripperEvent",
    "JointState",
    "JointSweep",
    "LRFSpec",
    "ObjectSpec",
    "ObjectState",
    "PileSpec",
    "RenderReply",
    "RenderRequest",
    "ResetReply",
    "ResetRequest",
    "ScanReply",
    "ScanRequest",
    "SceneSpec",
    "TableSpec",
    "Truth",
]

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,47}$")
Vec2 = tuple[float, float]
Q6 = tuple[float, float, float, float, float, float]


def _no_points() -> np.ndarray:
    return np.zeros((0, 3), dtype=np.float32)


class LRFSpec(Part):
    """The wrist line scanner. Geometry defaults from ``common.robot.LRF`` (a URG-04LX class sensor): the
    scan plane is the LRF y-z plane, ray direction (0, sin a, cos a), a in [-fov/2, fov/2] over n_rays.

    Measurement window: the sensor's 120 deg range is read over its central ~80 deg (227 rays at the sensor's
    own 0.353 deg step; a URG sets such a window by its start/end steps); the rest would only see the table
    and cost ray time.

    Range noise: the class's accuracy +-10 mm is read as ~3 sigma, so sigma_m defaults to 3 mm (the robot
    description's ``LRF.sigma_m`` says 2 mm; what the simulator applies is this field).
    """

    fov_rad: float = Field(_WINDOW_RAYS_DEFAULT * _STEP_RAD, gt=0.0, le=2 * math.pi,
                           description="measurement window [rad]")
    n_rays: int = Field(_WINDOW_RAYS_DEFAULT + 1, ge=1, le=5000, description="rays per scan line")
    range_min_m: float = Field(_LRF.range_min_m, ge=0.0, description="nearest valid return [m]")
    range_max_m: float = Field(_LRF.range_max_m, gt=0.0, description="farthest valid return [m]")
    sigma_m: float = Field(0.003, ge=0.0, le=0.1, description="gaussian range noise std [m]")
    dropout: float = Field(0.01, ge=0.0, lt=1.0, description="probability a valid return is lost")
    grazing_cos_min: float = Field(0.05, ge=0.0, lt=1.0, description="no return below this |cos incidence|")
    lines_per_view: int = Field(80, ge=1, le=2000, description="scan lines per view sweep")

    @model_validator(mode="after")
    def _ranges(self) -> LRFSpec:
        if self.range_max_m <= self.range_min_m:
            raise ValueError(f"range_max_m ({self.range_max_m}) must exceed range_min_m ({self.range_min_m})")
        return self


class ObjectSpec(Part):
    """One object placed explicitly: a catalogue model id and its pose."""

    name: str = Field(description="unique object name, e.g. 'cyl_top'")
    model_id: str = Field(min_length=1, description="catalogue model id, e.g. 'cylinder_r30_l150'")
    T_base_object: Pose

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"name must match {_NAME.pattern}, got {v!r}")
        return v


class PileSpec(Part):
    """A seeded random pile: objects dropped over a region, stacked apart, settled by physics."""

    counts: dict[str, int] = Field(description="catalogue model id -> number of objects")
    center_xy_m: Vec2 = (0.54, 0.0)
    size_xy_m: Vec2 = Field((0.20, 0.20), description="drop region extent [m]")
    drop_height_m: float = Field(0.10, gt=0.0, le=2.0, description="lowest drop centre above the table [m]")
    clearance_m: float = Field(0.005, ge=0.0, le=0.5, description="gap to objects below at drop [m]")
    pour_interval_s: float = Field(0.25, ge=0.0, le=5.0, description="physics time between two drops [s]: "
                                   "objects are poured one by one onto those already there (0: all at once, "
                                   "stacked as a tower that falls over)")

    @field_validator("counts")
    @classmethod
    def _counts(cls, v: dict[str, int]) -> dict[str, int]:
        if not v or sum(v.values()) <= 0:
            raise ValueError("counts must hold at least one object")
        bad = {k: n for k, n in v.items() if n < 0 or n > 200}
        if bad:
            raise ValueError(f"counts must be in 0..200, got {bad}")
        return v

    @field_validator("size_xy_m")
    @classmethod
    def _size(cls, v: Vec2) -> Vec2:
        if min(v) < 0:
            raise ValueError(f"size_xy_m must be >= 0, got {list(v)}")
        return v


class BoxSpec(Part):
    """An open box on the table (the bin, or the drop-off box): walls only, the table is its floor."""

    center_xy_m: Vec2 = (0.54, 0.0)
    inner_size_xy_m: Vec2 = Field((0.40, 0.40), description="inner extent along x, y [m]")
    wall_height_m: float = Field(0.10, gt=0.0, le=1.0)
    wall_thickness_m: float = Field(0.01, gt=0.0, le=0.2)
    walls: tuple[Literal["near", "far", "left", "right"], ...] = ("near", "far", "left", "right")

    @field_validator("inner_size_xy_m")
    @classmethod
    def _size(cls, v: Vec2) -> Vec2:
        if min(v) <= 0:
            raise ValueError(f"inner_size_xy_m must be > 0, got {list(v)}")
        return v


class TableSpec(Part):
    """The table the robot stands on; its top is the plane z = top_z_m of the base frame."""

    top_z_m: float = Field(0.0, ge=-1.0, le=1.0)
    center_xy_m: Vec2 = (0.35, 0.0)
    size_xy_m: Vec2 = (1.5, 1.5)


class SceneSpec(Part):
    """A scene: explicit objects and/or a random pile, table, optional bin, drop-off box, LRF settings."""

    name: str = "scene"
    seed: int = Field(0, ge=0, description="seeds the pile and the range noise")
    objects: tuple[ObjectSpec, ...] = ()
    pile: PileSpec | None = None
    table: TableSpec = TableSpec()
    bin: BoxSpec | None = None
    dropoff: BoxSpec | None = BoxSpec(center_xy_m=(0.10, -0.45), inner_size_xy_m=(0.30, 0.30),
                                      wall_height_m=0.15)
    lrf: LRFSpec = LRFSpec()
    settle_max_s: float = Field(4.0, ge=0.0, le=60.0, description="physics time allowed to settle [s]")

    @model_validator(mode="after")
    def _objects(self) -> SceneSpec:
        if not self.objects and self.pile is None:
            raise ValueError("a scene needs objects or a pile")
        names = [o.name for o in self.objects]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"objects: duplicate names {dup}")
        return self


class ObjectState(Part):
    name: str
    model_id: str
    T_base_object: Pose


class ResetRequest(Request):
    """Load a scene (None: the embedded paper scene); arm to the waiting posture, pile settled."""

    scene: SceneSpec | None = None


class ResetReply(Reply):
    scene_name: str = ""
    objects: tuple[ObjectState, ...] = ()
    settled: bool = False
    settle_time_s: float = Field(0.0, description="physics time the pile took to settle [s]")


class JointSweep(Part):
    """A scan sweep given in joint space: the arm moves linearly from q_start_rad to q_end_rad."""

    name: str = "custom"
    q_start_rad: JointsRad
    q_end_rad: JointsRad


class ScanRequest(Request):
    """Scan the named viewpoints (configured in the sim, e.g. front/up/left/right) and/or explicit sweeps."""

    viewpoints: tuple[str, ...] = Field(("front", "up", "left", "right"), max_length=64)
    sweeps: tuple[JointSweep, ...] = Field((), max_length=64)
    mode: Literal["placed", "physics"] | None = Field(None, description="placed: the arm set at each line, no "
                                                      "robot time passes; physics: the sweeps are arm motions "
                                                      "and the clock counts them; None: the sim's configured mode")
    return_to_start: bool = Field(True, description="physics: drive back to where the arm started (False: it "
                                  "stays at the last sweep's end, ``q_final_rad``)")
    lines: tuple[tuple[int, int], ...] | None = Field(None, max_length=64, description="per named view, in "
                                                      "order: sweep only its lines first..last (inclusive, 0-based, "
                                                      "of its solved lines; last < first sweeps them backwards): a "
                                                      "re-scan of where the pile changed; None: every line")

    @model_validator(mode="after")
    def _lines(self) -> ScanRequest:
        if self.lines is None:
            return self
        if len(self.lines) != len(self.viewpoints):
            raise ValueError(f"lines: {len(self.lines)} runs for {len(self.viewpoints)} viewpoints (one a view)")
        if any(min(run) < 0 for run in self.lines):
            raise ValueError(f"lines {self.lines}: line indices start at 0")
        return self


class ScanReply(Reply):
    """Points [m, base frame] with each one's sensor origin; grouped by view, views in request order."""

    points: Float32Array(3) = Field(default_factory=_no_points)
    origins: Float32Array(3) = Field(default_factory=_no_points)
    view_names: tuple[str, ...] = ()
    view_counts: tuple[int, ...] = Field((), description="points per view, in view order")
    T_base_sensor: tuple[Pose, ...] = Field((), description="sensor pose of every scan line, in order")
    line_counts: tuple[int, ...] = Field((), description="scan lines per view")
    compute_s: float = Field(0.0, description="wall time of ray casting and noise [s]")
    duration_s: float = Field(0.0, ge=0.0, description="robot time the scan's motions took (physics mode; placed: "
                              "0) [s]")
    q_final_rad: Q6 | None = Field(None, description="the arm's joints after the scan [rad]")
    q_first_rad: Q6 | None = Field(None, description="the first view's first line's joints, where its sweep starts "
                                   "[rad] (a caller can end its motions there)")
    solved_q_rad: Float32Array(6) = Field(default_factory=lambda: np.zeros((0, 6), np.float32),
                                          description="the solved lines' joints of each named view, whole views in "
                                          "view order (a caller picks ``lines`` of a view from them) [rad]")
    solved_counts: tuple[int, ...] = Field((), description="solved lines per named view")


class GripperEvent(Part):
    """A gripper command at a trajectory time. "open" goes to ``width_m`` (the finger gap [m]; None: the
    widest), "close" to a zero gap (the force limit sets the squeeze; ``width_m`` must be None)."""

    time_s: float = Field(ge=0.0, description="trajectory time of the command [s]")
    command: Literal["open", "close"]
    width_m: float | None = Field(None, gt=0.0, le=0.2, description="'open': finger gap to open to [m] "
                                  "(capped at the gripper's maximum); None: fully open")

    @model_validator(mode="after")
    def _width_on_open(self) -> GripperEvent:
        if self.width_m is not None and self.command != "open":
            raise ValueError(f"width_m is only for 'open', got command '{self.command}' with width_m "
                             f"{self.width_m}")
        return self


class ExecuteRequest(Request):
    """A timed joint trajectory (linear between waypoints) with gripper events, tracked in physics.

    Refused by the schema (an error reply naming the field): non-finite numbers, waypoints outside the joint
    ranges, joint velocity or acceleration over the UR5e's limits between waypoints
    (``common.messages.limits``), more than ``MAX_WAYPOINTS`` waypoints, gripper events after the end."""

    times_s: tuple[float, ...] = Field(min_length=1, max_length=MAX_WAYPOINTS,
                                       description="waypoint times from the start [s]")
    q_rad: Float32Array(6) = Field(description="(N, 6) joint waypoints [rad]")
    gripper: tuple[GripperEvent, ...] = Field((), max_length=1000)
    target: str | None = Field(None, description="object meant to be touched; its contacts are not reported")
    target_pose: Pose | None = Field(None, description="where the caller believes the object meant to be touched "
                                     "is (e.g. a detection) when it cannot name it: the hardware takes the object "
                                     "whose centre is nearest, within its match tolerance, as the target "
                                     "(``target`` wins when both are given)")
    settle_s: float = Field(0.3, ge=0.0, le=30.0, description="physics time after the last waypoint [s]")

    @model_validator(mode="after")
    def _shape(self) -> ExecuteRequest:
        t = self.times_s
        if len(t) != len(self.q_rad):
            raise ValueError(f"times_s has {len(t)} entries but q_rad has {len(self.q_rad)} rows")
        if t[0] < 0 or any(b <= a for a, b in itertools.pairwise(t)):
            raise ValueError("times_s must start >= 0 and increase strictly")
        if t[-1] > 600:
            raise ValueError(f"times_s ends at {t[-1]} s; at most 600 s")
        late = [e.time_s for e in self.gripper if e.time_s > t[-1] + self.settle_s]
        if late:
            raise ValueError(f"gripper: an event at {late[0]} s is after the trajectory's end "
                             f"({t[-1] + self.settle_s} s with settle_s)")
        problem = joint_range_problem(self.q_rad, "q_rad") or joint_motion_problem(np.asarray(t), self.q_rad)
        if problem:
            raise ValueError(problem)
        return self

    @field_validator("q_rad")
    @classmethod
    def _rows(cls, v: np.ndarray) -> np.ndarray:
        if not 1 <= len(v) <= MAX_WAYPOINTS:
            raise ValueError(f"q_rad has {len(v)} waypoints; 1 to {MAX_WAYPOINTS}")
        return v


class ContactReport(Part):
    robot_part: str = Field(description="robot geom (or body) name")
    other: str = Field(description="object name, 'table', 'bin_<wall>', 'dropoff_<wall>'")
    first_time_s: float
    max_depth_m: float


class ExecuteReply(Reply):
    """``completed`` only when the whole motion ran within the tracking tolerance. ``stopped``: a protective
    stop is in effect (this motion stopped, or an earlier one did): the sim refuses every motion until the cell
    clears it (``sim/clear_stop``) or resets the world."""

    completed: bool = False
    stopped: bool = Field(False, description="a protective stop is in effect after this request")
    duration_s: float = Field(0.0, description="physics time executed [s]")
    tracking_error_max_rad: float = 0.0
    tracking_error_final_rad: float = 0.0
    contacts: tuple[ContactReport, ...] = ()
    target: str | None = Field(None, description="the object taken as the target (named, or matched from "
                               "target_pose; None: none or no match); its contacts are not in ``contacts``")
    held: str | None = Field(None, description="object between the closed fingers at the end")
    lifted_m: float = Field(0.0, description="rise of the held object since the start [m]")
    q_final_rad: Q6 = (0.0,) * 6
    gripper_opening_m: float = 0.0
    objects: tuple[ObjectState, ...] = ()
    wall_time_s: float = 0.0


class ClearStopRequest(Request):
    """Clear a protective stop (only the cell may: the router's access control), saying why it is safe."""

    reason: str = Field(min_length=1, max_length=500, description="why the arm may move again (recorded)")


class ClearStopReply(Reply):
    cleared: bool = Field(False, description="a stop was in effect and is cleared")
    stop_reason: str = Field("", description="what had stopped the arm")


class JointState(Message):
    t_sim_s: float
    q_rad: Q6
    qd_rad_s: Q6
    gripper_opening_m: float


class Truth(Message):
    """Ground-truth object poses (evaluation and viewing only)."""

    t_sim_s: float
    objects: tuple[ObjectState, ...]
    held: str | None = None


class RenderRequest(Request):
    width: int = Field(640, ge=16, le=1920)
    height: int = Field(480, ge=16, le=1080)
    lookat_m: tuple[float, float, float] = (0.35, 0.0, 0.25)
    distance_m: float = Field(2.0, gt=0.0)
    azimuth_deg: float = 150.0
    elevation_deg: float = -30.0


class RenderReply(Reply):
    png_b64: str = Field("", description="the image as a PNG, standard base64")
    width: int = 0
    height: int = 0
