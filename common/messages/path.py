"""Messages of the path phase (phase 4, section 2.5): ``binpick/path/plan``.

Frames and units: every pose and point is in the robot ``base`` frame [m]; joint vectors are the six UR5e
joints in ``common.robot.JOINT_NAMES`` order [rad]; ``T_base_tcp`` places the hand frame Sigma_E (``tcp``).

The trajectory (``PathReply.times_s``, ``q_rad``, ``gripper``) has the shape of ``ExecuteRequest``
(``common.messages.sim``): ``ExecuteRequest(times_s=r.times_s, q_rad=r.q_rad, gripper=r.gripper)`` runs it.
Waypoints travel as float32 like every array on the bus: the quantisation is <= 4.8e-7 rad at |q| <= 2 pi
(< 1 um at the TCP), far below the 5 mm octree resolution. The exact float64 configurations where it matters
(each segment's start and end, the grasp configuration) are in ``PathSegment.q_start_rad`` / ``q_end_rad``.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from common.messages.base import Float32Array, Part, Pose, Reply, Request
from common.messages.limits import JointsRad
from common.messages.sim import BoxSpec, GripperEvent

__all__ = [
    "PathGrasp",
    "PathObject",
    "PathRejection",
    "PathReply",
    "PathRequest",
    "PathSegment",
    "PathTimings",
    "SubTarget",
]

Q6 = tuple[float, float, float, float, float, float]
Vec3 = tuple[float, float, float]


def _finite(name: str, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
    if v is not None and not all(math.isfinite(x) for x in v):
        raise ValueError(f"{name} must be finite, got {list(v)}")
    return v


def _no_points() -> np.ndarray:
    return np.zeros((0, 3), dtype=np.float32)


def _no_q() -> np.ndarray:
    return np.zeros((0, 6), dtype=np.float32)


class PathGrasp(Part):
    """One grasp to reach: the TCP pose at the grasp, how to approach it, the finger gap.

    The hand approaches along ``approach_dir`` (unit, base frame; default: the hand's own Z_E) from the
    pre-grasp pose ``pregrasp_distance_m`` back along it, closes, and lifts back out along the same axis.
    ``q_rad`` / ``branch`` / ``phi_s_rad`` are the grasp planner's IK answer, kept for the record; the path
    planner re-solves all 8 branches itself."""

    T_base_tcp: Pose
    approach_dir: Vec3 | None = Field(None, description="unit approach direction (base); None: Z_E of the pose")
    pregrasp_distance_m: float = Field(0.10, ge=0.0, le=0.5, description="pre-grasp stand-off [m]")
    opening_m: float = Field(0.09, gt=0.0, le=0.2, description="finger gap while approaching [m]")
    object_width_m: float | None = Field(None, gt=0.0, description="object width between the fingers [m] "
                                         "(the gap once closed); None: from the fitted model")
    pattern: str = Field("", description="the grasp pattern (Fig. 8), for the record")
    q_rad: Q6 | None = None
    branch: int | None = Field(None, ge=0, le=7)
    phi_s_rad: float | None = None

    @field_validator("approach_dir", "q_rad")
    @classmethod
    def _finite_values(cls, v, info):
        return _finite(info.field_name, v)


class PathObject(Part):
    """A fitted object of the scene: ``object_id`` (unique), catalogue ``model_id``, pose."""

    object_id: str = Field(min_length=1, max_length=64)
    model_id: str = Field(min_length=1)
    T_base_object: Pose


class SubTarget(Part):
    """A user via point (the paper's sub-target, Fig. 11): a joint configuration or a TCP pose (one of them).
    A TCP pose is solved with the IK branch of least phi_s from the waiting posture."""

    name: str = Field(min_length=1, max_length=64)
    q_rad: Q6 | None = None
    T_base_tcp: Pose | None = None

    @field_validator("q_rad")
    @classmethod
    def _finite_q(cls, v):
        return _finite("q_rad", v)

    @model_validator(mode="after")
    def _one_of(self) -> SubTarget:
        if (self.q_rad is None) == (self.T_base_tcp is None):
            raise ValueError(f"sub-target '{self.name}' needs exactly one of q_rad or T_base_tcp")
        return self


class PathRequest(Request):
    """Plan a pick and place: waiting posture -> [sub-target] -> pre-grasp -> approach -> close -> lift ->
    [sub-target] -> place -> open -> retreat -> waiting.

    ``grasps`` are tried in rank order (the first one that yields a plan is used). ``cloud`` is the merged
    scene cloud; points of the target (within the configured margin of its fitted model) are left out of the
    checks near the grasp, and the target itself travels with the hand after closing. ``sub_targets`` /
    ``T_base_place`` / ``q_wait_rad`` replace the service's configured ones when given."""

    grasps: list[PathGrasp] = Field(min_length=1, max_length=64)
    q_current_rad: JointsRad
    q_wait_rad: JointsRad | None = Field(None, description="waiting posture; None: the configured one")
    cloud: Float32Array(3) = Field(default_factory=_no_points, description="(N, 3) scene points [m], base")
    objects: list[PathObject] = Field(default_factory=list, description="fitted objects, target included")
    target_id: str = Field(min_length=1, description="object_id of the object to pick")
    sub_targets: list[SubTarget] | None = Field(None, description="None: the configured sub-targets")
    T_base_place: Pose | None = Field(None, description="TCP pose at release; None: the configured one")
    bin: BoxSpec | None = Field(None, description="the bin's walls, checked exactly; None: the configured bin")
    dropoff: BoxSpec | None = Field(None, description="the drop-off box's walls, checked exactly (with "
                                    "``T_base_place`` above it); None: the configured box")
    allow_fallback: bool = Field(True, description="try the sampling planner when no route is free")

    @field_validator("q_current_rad", "q_wait_rad")
    @classmethod
    def _finite_q(cls, v, info):
        return _finite(info.field_name, v)


SegmentName = Literal["to_pregrasp", "approach", "close", "lift", "to_place", "open", "retreat", "to_wait"]


class PathSegment(Part):
    """One segment of the plan. ``planner``: "direct" (one joint-space line), "sub_target" (via ``via``),
    "ompl" (the sampling fallback), "cartesian" (straight TCP line, IK continuity), "gripper" (a dwell).
    ``branch`` / ``phi_s_rad``: the IK branch of the end configuration and its phi_s (Eq. 3) from the
    waiting posture (-1 / 0 where the end is not an IK solution). ``cost_rad``: joint travel sum |dq|.
    ``check``: the dense check of the segment as planned ("free"); ``n_checked``: configurations checked
    (this segment's candidates included)."""

    name: SegmentName
    planner: Literal["direct", "sub_target", "ompl", "cartesian", "gripper"]
    via: tuple[str, ...] = ()
    q_start_rad: Q6
    q_end_rad: Q6
    branch: int = -1
    phi_s_rad: float = 0.0
    cost_rad: float = 0.0
    t_start_s: float = 0.0
    t_end_s: float = 0.0
    check: str = "free"
    n_checked: int = 0
    blocked: tuple[str, ...] = Field((), description="cheaper routes tried first and why each was blocked")


class PathRejection(Part):
    """Why a grasp (``grasp_index``), a branch, a route or an input was not used."""

    grasp_index: int = -1
    branch: int = -1
    stage: str = Field(description="input, ik, approach, lift, to_pregrasp, place, to_place, retreat, to_wait")
    reason: str


class PathTimings(Part):
    """Wall time of each stage [s]."""

    scene_s: float = 0.0
    ik_s: float = 0.0
    routes_s: float = 0.0
    fallback_s: float = 0.0
    timing_s: float = 0.0
    total_s: float = 0.0


class PathReply(Reply):
    """The timed trajectory (ExecuteRequest's shape), its segments, cost, timings and rejection reasons."""

    times_s: tuple[float, ...] = Field((), description="waypoint times from the start [s], increasing")
    q_rad: Float32Array(6) = Field(default_factory=_no_q, description="(N, 6) joint waypoints [rad]")
    gripper: tuple[GripperEvent, ...] = ()
    segments: list[PathSegment] = Field(default_factory=list)
    grasp_index: int = Field(-1, description="index of the grasp used in the request's ranked list")
    branch: int = Field(-1, description="IK branch of the grasp configuration")
    phi_s_rad: float = Field(0.0, description="phi_s (Eq. 3) of the pre-grasp configuration [rad]")
    planner: str = Field("", description="direct, sub_target or ompl: the hardest planner any segment needed")
    total_cost_rad: float = Field(0.0, description="sum of the segments' joint travel [rad]")
    duration_s: float = 0.0
    n_checked: int = Field(0, description="configurations collision-checked [count]")
    rejections: list[PathRejection] = Field(default_factory=list)
    timings: PathTimings = Field(default_factory=PathTimings)
