"""Configuration of the grasp service: frozen pydantic models with documented defaults and units.

The defaults give about 800 candidates for the paper's cylinder and about 1,200 for the square pillar
(four face turns), the scale the timing goal is stated for.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from common.collision.hand_cloud import HandCloudPolicy

__all__ = ["AntipodalConfig", "GraspConfig", "HandConfig", "PatternConfig", "ReachConfig"]

_FROZEN = ConfigDict(frozen=True, extra="forbid")
_DEG = math.pi / 180


class PatternConfig(BaseModel):
    """The five search patterns of Fig. 8: ranges and steps. Angles are swept symmetrically, +-step up to
    +-max (0 itself belongs to the horizontal pattern)."""

    model_config = _FROZEN

    enabled: tuple[Literal["horizontal", "pitch", "roll", "yaw_end", "pitch_end"], ...] = (
        "horizontal", "pitch", "roll", "yaw_end", "pitch_end")
    axis_step_m: float = Field(0.005, gt=0, description="(a) horizontal: step along the grasp axis [m]")
    end_inset_m: float = Field(0.005, ge=0, description="the span along the axis stops this far in from "
                               "the ends, beyond the finger half-width [m]")
    angle_axis_step_m: float = Field(0.01, gt=0, description="(b, c) positions along the axis for pitch "
                                     "and roll [m]")
    pitch_max_rad: float = Field(30 * _DEG, ge=0, le=math.pi / 2, description="(b) tilt about Y_E [rad]")
    pitch_step_rad: float = Field(10 * _DEG, gt=0, description="(b) [rad]")
    roll_max_rad: float = Field(90 * _DEG, ge=0, le=math.pi, description="(c) turn about the axis [rad] "
                                "(continuous symmetry; a square pillar uses its face turns instead)")
    roll_step_rad: float = Field(10 * _DEG, gt=0, description="(c) [rad]")
    yaw_end_max_rad: float = Field(45 * _DEG, ge=0, le=math.pi / 2, description="(d) about Z_E at the ends")
    yaw_end_step_rad: float = Field(7.5 * _DEG, gt=0, description="(d) [rad]")
    pitch_end_max_rad: float = Field(45 * _DEG, ge=0, le=math.pi / 2, description="(e) about Y_E at the ends")
    pitch_end_step_rad: float = Field(7.5 * _DEG, gt=0, description="(e) [rad]")
    both_hand_directions: bool = Field(True, description="X_E along +axis and -axis (the hand turned by pi "
                                       "about Z_E: the same grasp, another wrist angle and LRF side)")


class HandConfig(BaseModel):
    """The hand interference model (Fig. 9) and the exact checks."""

    model_config = _FROZEN

    opening: Literal["max", "fit"] = Field(
        "fit", description="finger gap while approaching: 'fit' the object's width plus the clearance each "
        "side (the path planner opens the gripper to it before the approach: tighter spots become "
        "graspable); 'max' the gripper fully open")
    clearance_m: float = Field(0.01, ge=0, description="'fit': finger gap beyond the object's width, each "
                               "side [m]")
    tight_clearance_m: float = Field(0.005, ge=0, description="'fit': when no grasp is found with "
                                     "``clearance_m``, the search runs again with this much room each side (a "
                                     "target close to a wall or a neighbour) [m]; >= ``clearance_m``: no retry")
    max_oblique_ratio_round: float = Field(1.12, ge=1.0, description="a cylinder gripped across a width "
                                           "over this times its diameter (yawed more than ~27 deg) is too wide: "
                                           "in the simulator 0 of 3 yaw_end picks at 1.26 held, all at <= 1.08 "
                                           "did")
    min_clearance_m: float = Field(0.003, ge=0, description="less room than this each side: too wide [m]")
    opening_quantum_m: float = Field(0.005, gt=0, description="openings are rounded up to this step [m]")
    cloud_octree_m: float = Field(0.002, gt=0, description="octree voxel of the cloud for the hand [m]")
    max_exact_counts: int = Field(8, ge=0, description="rejected poses per request (in rank order) whose "
                                  "points are counted exactly, and re-admitted if the exact count is zero")
    cloud: HandCloudPolicy = Field(default_factory=HandCloudPolicy, description="the cloud points the hand "
                                   "is checked against, shared with the path planner (common.collision.hand_cloud)")
    object_margin_m: float = Field(0.003, ge=0, description="hand vs fitted objects and walls margin [m]")
    table_margin_m: float = Field(0.005, ge=0, description="every hand part stays this far above the table")
    max_backoff_m: float = Field(0.015, ge=0, description="a TCP whose fingertips would come below the table "
                                 "margin is backed off the axis along -Z_E by up to this [m]")
    max_backoff_mesh_m: float = Field(0.03, ge=0, description="the same for a mesh part's candidates, whose "
                                      "pads are measured on its mesh where they end up (they must still touch, "
                                      "within the cone): in the simulator a hex bolt lying on the table was "
                                      "taken end to end 22 mm back, an L-angle 26 mm back (20 mm: neither) [m]")
    shallow_backoff_m: float = Field(0.015, ge=0, description="when no full-depth candidate gives a grasp, "
                                     "the search runs again on copies backed off by this along -Z_E (the "
                                     "fingertips then reach 5 mm below the axis): clears a wall top or a "
                                     "neighbour just below the fingertips [m] (0: none). An exhaustive search "
                                     "checks both at once, the copies ranked after every full-depth one")
    shallow_backoff_flat_m: float = Field(0.025, ge=0, description="the same for a model with flat side "
                                          "faces (a square pillar): the fingertips then grip the faces over "
                                          "their upper 15 mm of a 40 mm pillar [m]")
    pre_grasp_distance_m: float = Field(0.08, ge=0, description="straight approach along Z_E [m]")
    neighbourhood_m: float = Field(0.02, ge=0, description="the hand checks see the cloud within the hand's "
                                   "reach of the grasp axis (swept, backed off) plus this [m]")

    def cloud_policy(self) -> HandCloudPolicy:
        """The points the hand is checked against (``common.collision.hand_cloud``); the path planner checks
        the approach with the same policy."""
        return self.cloud


class ReachConfig(BaseModel):
    """Reachability (IK, joint limits), the arm at grasp and pre-grasp, ranking."""

    model_config = _FROZEN

    ranking: Literal["closest", "phi_s"] = Field("closest", description="'closest' (the paper): nearest "
                                                 "the robot, phi_s as tie-break; 'phi_s': least joint motion")
    pattern_rank: dict[str, int] = Field(
        default_factory=lambda: {"horizontal": 0, "roll": 0, "pitch": 1, "pitch_end": 1, "yaw_end": 2,
                                 "antipodal": 0},
        description="within a distance tie, lower ranks first, then phi_s: X_E along the axis holds best; "
        "a yawed grasp near the end of the axis slips most often in the simulator (0..9); 'antipodal': a mesh "
        "part's grasp set")

    @field_validator("pattern_rank")
    @classmethod
    def _ranks(cls, v: dict[str, int]) -> dict[str, int]:
        names = ("horizontal", "pitch", "roll", "yaw_end", "pitch_end", "antipodal")
        bad = {k: r for k, r in v.items() if k not in names or not 0 <= r <= 9}
        if bad:
            raise ValueError(f"pattern_rank: {bad} invalid; patterns: {', '.join(names)}; ranks 0..9")
        return v

    tie_m: float = Field(0.005, gt=0, description="distances within this bin count as a tie [m]")
    quality_weight_m: float = Field(0.05, ge=0, description="'closest': a candidate of a mesh part's grasp set "
                                    "ranks as if (1 - its quality) x this farther from the robot [m]: among "
                                    "grasps about as near, the better held first")
    robot_point_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="distance is measured horizontally from this point's vertical [m]")
    max_grasps: int = Field(5, ge=1, description="stop once this many grasps are accepted")
    check_arm: bool = Field(True, description="arm capsules vs cloud, objects, walls, table")
    arm_margin_m: float = Field(0.005, ge=0, description="arm capsules grown by this [m]")
    arm_ignore_target: bool = Field(False, description="leave the target's points out of the arm check")
    max_joint_jump_rad: float = Field(1.0, gt=0, description="pre-grasp to grasp: no joint moves more [rad]")
    arm_octree_m: float = Field(0.01, gt=0, description="octree voxel of the cloud for the arm check [m]")
    chunk: int = Field(64, ge=1, description="candidates per batch through the checks, in rank order")
    exhaustive: bool = Field(False, description="check every candidate (full rejection statistics) instead "
                             "of stopping once max_grasps are found")


class AntipodalConfig(BaseModel):
    """A mesh part's own grasp set (``services.grasp.antipodal``) and how the hand is measured on a mesh
    (``services.grasp.mesh_grip``): the finger pads' contacts by ray casting, the palm and the LRF housing
    against the part's convex pieces."""

    model_config = _FROZEN

    n_samples: int = Field(1500, ge=1, le=100_000, description="surface points drawn as first contacts "
                           "(area-weighted; the closing line runs along each one's inward normal)")
    friction: float = Field(0.4, gt=0, le=2.0, description="finger-part friction coefficient: contact "
                            "normals within atan(friction) of the closing line (21.8 deg at 0.4)")
    n_approaches: int = Field(12, ge=1, le=72, description="approach directions Z_E about each closing "
                              "line, evenly spaced, each with the hand both ways round (X_E and -X_E)")
    max_grasps: int = Field(300, ge=1, le=5000, description="grasps kept in the set, best first")
    margin_m: float = Field(0.003, ge=0, description="the hand grown by this against the part [m] (the "
                            "service's object margin)")
    min_clearance_m: float = Field(0.003, ge=0, description="the width plus this each side must fit the "
                                   "stroke [m] (the service's too-wide limit)")
    min_patch_m2: float = Field(5e-5, ge=0, description="a finger pad's contact patch smaller than this "
                                "(2 cells of the 5 mm ray grid) is no grip [m^2]")
    contact_tol_m: float = Field(0.0005, gt=0, description="pad rays hitting within this of the contact "
                                 "form the contact patch; the sampled pair must be the contact within it [m]")
    pad_step_m: float = Field(0.005, gt=0, description="ray grid over each finger's inner face [m]")
    pad_inset_m: float = Field(0.0015, ge=0, description="the part must reach at least this far up the "
                               "finger's own inner face from its tip, near the contact [m]: a sliver under the "
                               "fingertip (or under the margin round it) is lost to a pose error that size (the "
                               "bracket's 6 mm plate 1 mm above fingertips backed off to clear the table: "
                               "nothing between the fingers)")
    max_offcentre_m: float = Field(0.004, ge=0, description="a grasp whose contacts are centred more than "
                                   "this off the TCP (a re-measured, backed-off one) is no grip: one finger "
                                   "pushes the part that far before the other touches [m]")
    distinct_m: float = Field(0.01, ge=0, description="a grasp within this of a better one's TCP [m] ...")
    distinct_rad: float = Field(40 * _DEG, ge=0, description="... and turned less than this from it [rad] "
                                "is a duplicate")
    patch_area_ref_m2: float = Field(1e-4, gt=0, description="a contact patch this large rates 1 [m^2]")
    room_ref_m: float = Field(0.03, gt=0, description="room for the approach: the palm this far from the "
                              "part rates 1 [m] ...")
    finger_room_m: float = Field(0.01, gt=0, description="... times the stroke left beside the part, this "
                                 "much each side rating 1 (the service's finger clearance) [m]")
    weights: tuple[float, float, float, float] = Field(
        (0.35, 0.25, 0.25, 0.15), description="quality = weighted mean of friction alignment, contact "
        "patches (area x flatness), closeness to the centre of mass, room for the approach")


class GraspConfig(BaseModel):
    """Top-level configuration of the grasp service."""

    model_config = _FROZEN

    reference_point_m: tuple[float, float, float] = Field(
        (0.45, 0.0, 0.50), description="Fig. 7(b): the closest circumference point is sought from here "
        "(default: the TCP at the waiting posture, so lying objects are first approached from above) [m]")
    table_z_m: float = Field(0.0, description="table top [m] unless the request gives one")
    catalogue: str | None = Field(None, description="catalogue JSON (None: common/parts/catalogue.json)")
    max_points: int = Field(500_000, gt=0, description="larger clouds are refused")
    max_in_wall_share: float = Field(0.2, ge=0.0, le=1.0, description="a target whose fitted volume lies "
                                     "more than this share inside the bin's walls (shrunk 3 mm) is refused "
                                     "before any candidate: a fit to a wall, not a part (the Euro box's 20 mm "
                                     "walls: square pillars fitted along their tops, tried first every cycle)")
    max_rejection_records: int = Field(5000, ge=0, description="cap on per-candidate records in a reply")
    patterns: PatternConfig = PatternConfig()
    hand: HandConfig = HandConfig()
    reach: ReachConfig = ReachConfig()
    antipodal: AntipodalConfig = AntipodalConfig()
