"""Messages of the grasp phase (phase 3, the paper's section 2.4): ``binpick/grasp/plan``.

The request names the target among the fitted objects, carries the scene cloud and the bin; the reply ranks
the collision-free reachable grasps and says, for every rejected candidate, why. Frames: every pose is in the
robot ``base`` frame; ``T_base_hand`` is the TCP (the paper's Sigma_E: Z_E the approach direction, the
fingers closing along Y_E, X_E = Y_E x Z_E: along the grasp axis for the five patterns).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from common.messages.base import Float32Array, Part, Pose, Reply, Request
from common.messages.sim import BoxSpec

__all__ = [
    "PATTERN_NAMES",
    "REJECTION_REASONS",
    "Grasp",
    "GraspObject",
    "GraspOptions",
    "GraspReply",
    "GraspRequest",
    "GraspTimings",
    "Rejection",
    "Rejections",
]

PATTERN_NAMES = ("horizontal", "pitch", "roll", "yaw_end", "pitch_end", "antipodal")
"""The paper's five search patterns (Fig. 8 a-e) along a grasp axis, and ``antipodal``: a grasp of the mesh
part's own grasp set (antipodal contacts sampled on its surface, ``services.grasp.antipodal``)."""

REJECTION_REASONS = ("too_wide", "no_grip", "table", "hand_cloud", "hand_object", "bin_wall", "hand_target", "approach",
                     "unreachable", "joint_limit", "arm_grasp", "arm_pregrasp")
"""Why a candidate is rejected, in the order the checks run (cheap first). ``hand_target``: a part of the
hand (not the region between the fingers) would enter the target itself, e.g. a yawed finger on its body
(on a mesh part: measured on its mesh and convex pieces with the cheap checks). ``no_grip`` (a mesh part): a
finger pad would touch nothing, or touch where the surface is inclined beyond the friction cone."""

PatternName = Literal["horizontal", "pitch", "roll", "yaw_end", "pitch_end", "antipodal"]
ReasonName = Literal["too_wide", "no_grip", "table", "hand_cloud", "hand_object", "bin_wall", "hand_target",
                     "approach", "unreachable", "joint_limit", "arm_grasp", "arm_pregrasp"]
Vec3 = tuple[float, float, float]
Joints = tuple[float, float, float, float, float, float]


class GraspObject(Part):
    """A fitted object (a recognition ``Detection`` with a name): the target or an obstacle."""

    object_id: str = Field(min_length=1, max_length=64, description="unique name within the request")
    model_id: str = Field(min_length=1, description="catalogue model id (or a key of GraspRequest.models)")
    T_base_object: Pose


class GraspOptions(Part):
    """Per-request overrides of the service config; None keeps the configured value."""

    max_grasps: int | None = Field(None, ge=1, le=100, description="stop once this many grasps are found")
    patterns: list[PatternName] | None = Field(None, description="patterns to search (default: all: the five "
                                               "along the grasp axis, and a mesh part's grasp set, 'antipodal')")
    ranking: Literal["closest", "phi_s"] | None = Field(
        None, description="'closest': the paper's grasp closest to the robot, phi_s as tie-break; "
        "'phi_s': least joint motion from the waiting posture")
    pre_grasp_distance_m: float | None = Field(None, ge=0.0, le=0.5, description="straight approach length [m]")
    check_arm: bool | None = Field(None, description="check the arm (not only the hand) at grasp and pre-grasp")
    max_rejection_records: int | None = Field(None, ge=0, le=100_000, description="cap on `rejections`")
    exhaustive: bool | None = Field(None, description="check every candidate (full rejection counts) instead "
                                    "of stopping once max_grasps are found")


class GraspRequest(Request):
    """Plan grasps on ``target_id`` among ``objects``, against ``cloud`` and the bin."""

    target_id: str = Field(min_length=1, description="object_id of the target in `objects`")
    objects: list[GraspObject] = Field(min_length=1, description="every fitted object, the target included")
    cloud: Float32Array(3) = Field(description="(N, 3) measured scene points [m], base frame")
    bin: BoxSpec | None = Field(None, description="the bin's walls (None: no bin)")
    table_z_m: float | None = Field(None, ge=-1.0, le=1.0, description="table top height [m]; None: config")
    models: dict[str, dict] = Field(
        default_factory=dict, description="optional specs overriding the catalogue: id -> "
        "{'shape': 'cylinder', 'radius_m', 'length_m'} | {'shape': 'square_pillar', 'side_m', 'length_m'}")
    options: GraspOptions = Field(default_factory=GraspOptions)


class Grasp(Part):
    """One collision-free reachable grasp, best first in the reply."""

    T_base_hand: Pose = Field(description="the TCP at the grasp (Sigma_E)")
    T_base_pregrasp: Pose = Field(description="the TCP at the pre-grasp: backed off along -Z_E")
    approach_dir: Vec3 = Field(description="unit approach direction Z_E, base frame")
    pre_grasp_distance_m: float = Field(ge=0.0, description="straight approach from pre-grasp to grasp [m]")
    opening_m: float = Field(gt=0.0, description="finger gap while approaching [m]")
    object_width_m: float = Field(gt=0.0, description="the object's width between the fingers [m]")
    pattern: PatternName
    candidate: int = Field(ge=0, description="the candidate's index in this request's search")
    axis_s_m: float = Field(description="position along the grasp axis, from its origin [m]")
    backoff_m: float = Field(0.0, ge=0.0, description="TCP backed off the axis along -Z_E to keep the "
                             "fingertips above the table [m]")
    angle_rad: float = Field(description="the pattern's angle (pitch, roll or yaw) [rad]; 0 for horizontal")
    face_turn: int = Field(ge=0, description="symmetry turn about the axis (square pillar: the face pair)")
    quality: float = Field(0.0, ge=0.0, le=1.0, description="'antipodal': the grasp's quality in the part's "
                           "grasp set (higher is better); 0 for the patterns")
    ik_branch: int = Field(ge=0, le=7, description="closed-form IK branch (common.ik)")
    q_rad: Joints = Field(description="joint angles at the grasp [rad], turn nearest the waiting posture")
    q_pregrasp_rad: Joints = Field(description="joint angles at the pre-grasp, same branch [rad]")
    phi_s_rad: float = Field(ge=0.0, description="the paper's phi_s (Eq. 3) of q_rad [rad]")
    distance_m: float = Field(ge=0.0, description="ranking distance from the robot [m]")


class Rejection(Part):
    """Why one candidate was rejected: the first failing check. ``detail`` names the part and what it hit;
    ``count`` is the number of cloud points for cloud hits; ``other`` the object id or wall name."""

    candidate: int = Field(ge=0)
    pattern: PatternName
    reason: ReasonName
    detail: str = ""
    count: int = Field(0, ge=0)
    other: str = ""
    tcp_position_m: Vec3 | None = Field(None, description="the candidate's TCP [m], base frame")
    approach_dir: Vec3 | None = Field(None, description="the candidate's Z_E, base frame")


class Rejections(Part):
    """The per-candidate records, column-wise (row i: ``candidate[i]`` was rejected for ``reason[i]``...):
    about ten times cheaper to build and parse than a list of objects for ~1,000 candidates. Iterating
    (or ``rows()``) gives them as ``Rejection`` values."""

    candidate: list[int] = Field(default_factory=list)
    pattern: list[PatternName] = Field(default_factory=list)
    reason: list[ReasonName] = Field(default_factory=list)
    detail: list[str] = Field(default_factory=list)
    count: list[int] = Field(default_factory=list)
    other: list[str] = Field(default_factory=list)
    tcp_position_m: Float32Array(3) = Field(default_factory=lambda: np.zeros((0, 3), np.float32),
                                            description="(N, 3) each candidate's TCP [m], base frame")
    approach_dir: Float32Array(3) = Field(default_factory=lambda: np.zeros((0, 3), np.float32),
                                          description="(N, 3) each candidate's Z_E, base frame")

    @model_validator(mode="after")
    def _same_lengths(self) -> Rejections:
        n = {len(self.candidate), len(self.pattern), len(self.reason), len(self.detail), len(self.count),
             len(self.other), len(self.tcp_position_m), len(self.approach_dir)}
        if len(n) != 1:
            raise ValueError("rejection columns must have equal lengths")
        return self

    def __len__(self) -> int:
        return len(self.candidate)

    def __iter__(self):  # rows, not (field, value) pairs: ``for r in reply.rejections``
        return iter(self.rows())

    def rows(self) -> list[Rejection]:
        pos, app = self.tcp_position_m.tolist(), self.approach_dir.tolist()
        return [Rejection(candidate=c, pattern=p, reason=r, detail=d, count=n, other=o, tcp_position_m=tuple(x),
                          approach_dir=tuple(a))
                for c, p, r, d, n, o, x, a in zip(self.candidate, self.pattern, self.reason, self.detail,
                                                  self.count, self.other, pos, app, strict=True)]


class GraspTimings(Part):
    """Wall time of each stage [s]."""

    candidates_s: float = 0.0
    hand_s: float = Field(0.0, description="table, hand-cloud and swept approach checks")
    obstacles_s: float = Field(0.0, description="hand vs fitted objects and bin walls (fcl)")
    ik_s: float = 0.0
    arm_s: float = 0.0
    total_s: float = 0.0


class GraspReply(Reply):
    """Ranked grasps (best first); ``ok=False`` with a reason when none was found."""

    target_id: str = ""
    grasps: list[Grasp] = Field(default_factory=list)
    search_pass: Literal["", "full", "shallow", "both", "tight"] = Field(
        "", description="the search that answered: 'full' the full-depth candidates; 'shallow' (none found) "
        "their copies backed off along the approach; 'both' the two at once (exhaustive); 'tight' (none "
        "yet) both, with the tight finger clearance; '' bad input. The counts and records below are that "
        "search's")
    n_candidates: int = Field(0, ge=0, description="candidates generated by the patterns and the part's grasp "
                              "set (in that search)")
    n_unchecked: int = Field(0, ge=0, description="candidates neither returned nor rejected: ranked below "
                             "the returned grasps, so left unchecked (or surplus) once enough were found")
    rejected: dict[str, int] = Field(default_factory=dict, description="reason -> candidates rejected")
    rejections: Rejections = Field(default_factory=Rejections, description="per-candidate records (capped)")
    n_points_used: int = Field(0, ge=0, description="cloud points the hand checks used: near the target, not "
                               "the table's, not explained by a fitted object or bin wall (checked exactly)")
    timings: GraspTimings = Field(default_factory=GraspTimings)
