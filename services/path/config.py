"""The path service's configuration: frozen, documented defaults, units in names; loadable from JSON
(``python -m services.path --config FILE.json``, ``PathConfig.model_validate_json``).

Defaults
- Sub-targets (the paper's user via points, Fig. 11): four TCP poses above the workspace, hand pointing down:
  high over the pile, over its left and right, and over the drop-off box. A JSON config may give joint
  configurations (``{"name", "q_rad"}``) or TCP poses (``{"name", "T_base_tcp": {"position_m", "quat_wxyz"}}``).
- The place pose: the TCP 0.40 m above the table over the sim's drop-off box (``SceneSpec.dropoff``, centre
  (0.10, -0.45), 0.30 m square, 0.15 m walls: the same box here), hand pointing down. The box walls are
  checked too; what lies in the box is not (no scan sees it): after 7-9 objects the heap reaches 0.22-0.25 m,
  where at 0.30 m the fingers arriving touched it (4 of 182 places on 20 bench piles).
- The bin: none by default (the paper's scene has none); give ``bin`` to check its walls exactly.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from common.collision.hand_cloud import HandCloudPolicy
from common.messages.base import Pose
from common.messages.path import SubTarget
from common.messages.sim import BoxSpec
from common.robot import JOINT_NAMES, Q_LOWER, Q_UPPER, Q_WAIT

__all__ = ["PathConfig", "down_pose"]

# Hand pointing down as in the waiting posture: Z_E = -z, X_E = -y, Y_E = -x of ``base``.
_R_DOWN = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def down_pose(x: float, y: float, z: float) -> Pose:
    """A TCP pose at (x, y, z) [m] with the hand pointing straight down."""
    T = np.eye(4)
    T[:3, :3] = _R_DOWN
    T[:3, 3] = (x, y, z)
    return Pose.from_matrix(T)


_DEFAULT_SUB_TARGETS = (
    SubTarget(name="above_pile", T_base_tcp=down_pose(0.45, 0.0, 0.60)),
    SubTarget(name="above_left", T_base_tcp=down_pose(0.35, 0.30, 0.50)),
    SubTarget(name="above_right", T_base_tcp=down_pose(0.35, -0.30, 0.50)),
    SubTarget(name="above_dropoff", T_base_tcp=down_pose(0.15, -0.40, 0.50)),
)


class PathConfig(BaseModel):
    """Planner settings. Lengths [m], angles [rad], times [s]."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    q_wait_rad: tuple[float, float, float, float, float, float] = tuple(float(x) for x in Q_WAIT)
    sub_targets: tuple[SubTarget, ...] = _DEFAULT_SUB_TARGETS
    use_sub_target_pairs: bool = Field(True, description="also route via ordered pairs of sub-targets")
    T_base_place: Pose = down_pose(0.10, -0.45, 0.40)
    dropoff: BoxSpec | None = BoxSpec(center_xy_m=(0.10, -0.45), inner_size_xy_m=(0.30, 0.30),
                                      wall_height_m=0.15)
    bin: BoxSpec | None = Field(None, description="the bin (sim's BoxSpec); a request's ``bin`` replaces it")
    catalogue_file: str | None = Field(None, description="object catalogue JSON; None: common/parts/catalogue.json")
    # -- dense checking ---------------------------------------------------------------------------------
    joint_step_rad: float = Field(0.03, gt=0.0, le=0.2, description="max joint change between checks [rad]")
    tcp_step_m: float = Field(0.01, gt=0.0, le=0.05, description="max TCP travel between checks [m]")
    octree_resolution_m: float = Field(0.005, gt=0.0, le=0.05)
    floor_clearance_m: float = Field(0.005, ge=0.0, description="cloud points this close to the table are "
                                     "the table (checked as a plane) [m]")
    table_margin_m: float = Field(0.002, ge=0.0, description="clearance kept above the table plane [m]")
    target_margin_m: float = Field(0.015, ge=0.0, description="cloud points this close to the target's "
                                   "fitted model are the target's own [m] (5 sigma of the LRF's 3 mm noise: "
                                   "at 10 mm single outliers above the target blocked the lift)")
    object_margin_m: float = Field(0.0, ge=0.0, description="fitted objects grown by this [m]")
    hand_cloud: HandCloudPolicy = Field(HandCloudPolicy(), description="the cloud points the hand (and the "
                                        "held object) is checked against on the approach and the lift: the grasp "
                                        "planner's policy (common.collision.hand_cloud); the arm sees the whole "
                                        "cloud")
    hand_octree_m: float = Field(0.002, gt=0.0, le=0.05, description="octree voxel of the hand's points [m]")
    held_shrink_m: float = Field(0.004, ge=0.0, description="the held object is shrunk by this, so contact "
                                 "with the objects it rested on is not a collision [m]")
    self_collision: bool = True
    escape_m: float = Field(0.015, ge=0.0, le=0.05, description="how far the lift may move the held object out "
                            "of the fitted neighbours it already overlaps at the grasp (fits a few mm off where "
                            "parts touch) before every pair is checked again; 0: never [m] (services.path.escape)")
    # -- straight approach, lift, retreat ---------------------------------------------------------------
    cartesian_step_m: float = Field(0.005, gt=0.0, le=0.05, description="IK sample spacing on a line [m]")
    max_ik_jump_rad: float = Field(0.2, gt=0.0, description="larger joint jump between samples: singular")
    lift_distance_m: float = Field(0.12, gt=0.0, le=0.5, description="straight lift after closing [m]")
    lift_mode: Literal["auto", "axis", "vertical", "retreat_vertical", "tilted"] = Field(
        "auto", description="the lift: 'axis' straight back out along the approach axis; 'vertical' straight "
        "up; 'retreat_vertical' ``lift_retreat_m`` back along the axis, then up to ``lift_distance_m`` in all; "
        "'tilted' up and sideways at ``lift_tilt_rad`` from vertical, toward the robot, then to either side, "
        "then away (the first free: out from under a neighbour that rests on the target's end); "
        "'auto' the first free of axis, vertical, retreat_vertical, tilted (a tilted lift in a pile can drag "
        "the object into a neighbour or a wall that a vertical one clears, and the other way round)")
    rim_clearance_m: float = Field(0.03, ge=0.0, le=0.3, description="after the lift, the held part goes on "
                                   "straight up until its lowest point is this far over the bin's rim, before any "
                                   "lateral move (a 0.22 m Euro box: a fixed 0.12 m lift left the part below the "
                                   "rim, and the transfer swept it into the wall) [m]")
    lift_tilt_rad: float = Field(0.785, ge=0.0, le=1.2, description="'tilted': the lift's angle from "
                                 "vertical [rad]")
    lift_retreat_m: float = Field(0.02, ge=0.0, le=0.2, description="'retreat_vertical': the first, axial "
                                  "part of the lift [m]")
    retreat_distance_m: float = Field(0.0, ge=0.0, le=0.5, description="straight retreat after release [m]; 0: "
                                      "none (the place is 0.25 m over the drop-off's walls and the way back is "
                                      "checked from there; an 8 cm line's corner cost 1.2-1.8 s of robot time)")
    max_grasps: int = Field(8, ge=1, le=64, description="ranked grasps tried at most")
    # -- fallback ---------------------------------------------------------------------------------------
    fallback_time_s: float = Field(1.0, gt=0.0, le=30.0, description="OMPL RRTConnect bound per route [s]")
    fallback_plan_s: float = Field(1.0, gt=0.0, le=60.0, description="OMPL time per request, all routes [s]: "
                                   "the fallback is bounded at 1 s per plan, not per leg")
    fallback_seed: int = Field(1, ge=0)
    # -- timing (services.path.motion: TOPP-RA through blended corners) ---------------------------------
    velocity_scale: float = Field(1.0, gt=0.0, le=1.0, description="share of the UR5e joint speed limits (the "
                                  "sim's servos get the speed fed forward: they track pi rad/s at 5 rad/s^2 "
                                  "within 0.01 rad, its protective stop is 0.15 rad)")
    acceleration_scale: float = Field(1.0, gt=0.0, le=1.0, description="share of the acceleration limits")
    blend_radius_rad: float = Field(0.2, ge=0.0, le=1.0, description="corners between legs (via points, the "
                                    "pre-grasp, the ends of the lift and the retreat) are cut this far (joint-space "
                                    "arc length) before and after the vertex, checked; 0: a stop at every corner")
    approach_blend_share: float = Field(0.3, ge=0.0, le=0.45, description="a blend into the approach takes at "
                                        "most this share of its length (the rest is the straight line)")
    sample_period_s: float = Field(0.01, gt=0.0, le=0.1, description="waypoint period of the timed trajectory")
    sweep_tcp_speed_m_s: float = Field(0.32, gt=0.0, le=2.0, description="TCP speed bound on a scan sweep: "
                                       "the line spacing at the LRF's line period (8 mm at 25 ms)")
    gripper_close_s: float = Field(0.6, gt=0.0, le=10.0, description="dwell for closing [s]")
    gripper_open_s: float = Field(0.4, gt=0.0, le=10.0, description="dwell for opening [s]")

    @model_validator(mode="after")
    def _within_limits(self) -> PathConfig:
        named = [("q_wait_rad", self.q_wait_rad)]
        named += [(f"sub-target '{st.name}' q_rad", st.q_rad) for st in self.sub_targets if st.q_rad is not None]
        for name, q in named:
            q = np.asarray(q, dtype=float)
            bad = np.flatnonzero((q < Q_LOWER) | (q > Q_UPPER))
            if len(bad):
                j = int(bad[0])
                raise ValueError(f"{name}[{j}] ({JOINT_NAMES[j]}) = {q[j]:.4f} rad is outside the joint limits "
                                 f"[{Q_LOWER[j]:.4f}, {Q_UPPER[j]:.4f}]")
        names = [st.name for st in self.sub_targets]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate sub-target names in {names}")
        return self

    @property
    def q_wait(self) -> np.ndarray:
        return np.asarray(self.q_wait_rad, dtype=float)

