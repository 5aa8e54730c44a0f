"""The robot description, defined once: UR5e arm, two-finger parallel gripper, wrist LRF, waiting posture.

Every other robot artefact is generated from this module: the MJCF (``common.robot_xml.robot_mjcf``), the
URDF (``common.robot_xml.robot_urdf``) and the collision model (``common.collision.robot_check``).

Frames (all lengths [m], angles [rad])
- ``base`` (the paper's Sigma_A; ROS ``base_link``): on the table top at the centre of the robot's foot,
  z up. The workspace and the pile are in front of the robot along +x (the paper's objects sit at
  x ~ 0.54, y ~ 0). The table top is the plane z = ``TABLE_Z_M``.
- ``dh0``: the UR controller's base frame, the origin of the DH chain, ``T_BASE_DH0`` = Rz(pi) from ``base``
  (in the DH convention +x lies behind the arm at q1 = 0; the turn puts the arm over +x of ``base`` at
  q1 = 0, exactly as ROS ``base_link`` vs UR ``base``).
- ``flange`` (ROS ``tool0``): DH frame 6, z out of the tool flange.
- ``tcp`` (the paper's hand frame Sigma_E): ``T_FLANGE_TCP`` is a pure offset of ``TCP_OFFSET_M`` along the
  flange z, so Z_E is the approach direction; the fingers close along Y_E; X_E = Y_E x Z_E is parallel to the
  object's grasp axis when grasping. The TCP sits between the fingers, ``TCP_DEPTH_M`` in from the fingertips
  (where the axis of a grasped object lies), so the tips reach 20 mm past the axis of a 60 mm cylinder while
  staying 10 mm above the table when the cylinder lies on it.
- ``lrf`` (the paper's Sigma_B): the laser range finder on the wrist, fixed on the flange at
  ``T_FLANGE_LRF``. Its scan plane is its y-z plane; the ray at scan angle theta has direction
  (0, sin theta, cos theta) in ``lrf``, so the central ray is parallel to the approach direction Z_E.
  The scan plane lies 55 mm off the fingers (along -X_E), so neither the palm nor the fingers cut it.
  Scans are swept by moving the wrist.

Joint order everywhere: ``JOINT_NAMES``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "ACC_LIMITS",
    "ARM_SHAPES",
    "DH_A",
    "DH_ALPHA",
    "DH_D",
    "EFFORT_LIMITS",
    "FINGER_NAMES",
    "GRIPPER",
    "HAND_SHAPES",
    "JOINT_NAMES",
    "LINK_MASSES",
    "LINK_NAMES",
    "LRF",
    "Q_LOWER",
    "Q_UPPER",
    "Q_WAIT",
    "TABLE_Z_M",
    "TCP_DEPTH_M",
    "TCP_OFFSET_M",
    "T_BASE_DH0",
    "T_FLANGE_LRF",
    "T_FLANGE_TCP",
    "VEL_LIMITS",
    "GripperSpec",
    "LrfSpec",
    "Shape",
    "finger_shapes",
    "lrf_ray_directions",
]

# --- UR5e arm (Universal Robots' published DH parameters) -------------------------------------------------
JOINT_NAMES = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
               "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
LINK_NAMES = ("shoulder_link", "upper_arm_link", "forearm_link",
              "wrist_1_link", "wrist_2_link", "wrist_3_link")
DH_D = np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996])
DH_A = np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0])

# Published range is +-360 deg for every joint; the elbow is limited to +-180 deg (as in ur_description),
# since beyond that the forearm folds into the upper arm.
Q_LOWER = np.array([-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi])
Q_UPPER = -Q_LOWER
VEL_LIMITS = np.full(6, math.pi)  # [rad/s]: published 180 deg/s for every UR5e joint
# [rad/s^2]: UR publishes no joint acceleration limit (the joints are limited by torque). Universal Robots'
# own MoveIt configuration times trajectories at 5.0 rad/s^2 for every UR joint
# (UniversalRobots/Universal_Robots_ROS2_Driver, ur_moveit_config/config/joint_limits.yaml: "chosen
# conservatively to work in most use cases"); ur_description's config/ur5e/joint_limits.yaml declares 180
# deg/s^2 (pi) as a placeholder for MoveIt's TOTG, and 1.4 is the URScript movej default. The sim's servos
# track 5.0 within 0.02 rad (docs/THROUGHPUT.md) under the effort limits below.
ACC_LIMITS = np.full(6, 5.0)
EFFORT_LIMITS = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])  # [N m]: size 3 / size 1 joints
LINK_MASSES = np.array([3.761, 8.058, 2.846, 1.37, 1.3, 0.365])  # [kg] (ur_description)
BASE_MASS = 4.0  # [kg]

T_BASE_DH0 = np.array([[-1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
TABLE_Z_M = 0.0

# Waiting posture: flange pointing straight down (Z_E = -z, X_E = -y, Y_E = -x of ``base``), TCP at
# (0.450, 0.000, 0.500), the LRF at (0.450, 0.055, 0.565) looking down on the pile in front of the robot.
# (The elbow-up, wrist-down branch of least phi_s; values rounded to 1e-4 rad.)
Q_WAIT = np.array([-0.3007, -1.6574, 1.2959, -1.2094, -1.5708, -0.3007])


class Shape(NamedTuple):
    """A collision primitive fixed to ``link``. ``kind``: "capsule" (size = (radius, half_length), axis z),
    "box" (size = half extents x, y, z) or "cylinder" (size = (radius, half_length), axis z).
    ``pos`` [m] and ``quat_wxyz`` place the shape's centre frame in the link frame."""

    name: str
    link: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


_QY90 = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)  # turns local z onto +x: capsules along a link's x


def _capsule_z(name: str, link: str, r: float, z0: float, z1: float) -> Shape:
    return Shape(name, link, "capsule", (r, (z1 - z0) / 2), (0.0, 0.0, (z0 + z1) / 2))


def _capsule_x(name: str, link: str, r: float, x0: float, x1: float, z: float) -> Shape:
    return Shape(name, link, "capsule", (r, abs(x1 - x0) / 2), ((x0 + x1) / 2, 0.0, z), _QY90)


# Link frames (as in the URDF and MJCF): link i's origin is DH frame i-1's origin, its z the axis of joint
# i, turning with q_i. The UR5e's lateral offsets (upper arm 138 mm along the shoulder axis, forearm 7 mm,
# wrist 1 at d4) place the tubes off the DH plane.
ARM_SHAPES = (
    Shape("base_link_0", "base_link", "cylinder", (0.076, 0.045), (0.0, 0.0, 0.045)),
    _capsule_z("shoulder_link_0", "shoulder_link", 0.062, 0.09, DH_D[0]),
    _capsule_z("upper_arm_link_0", "upper_arm_link", 0.062, 0.0, 0.138),
    _capsule_x("upper_arm_link_1", "upper_arm_link", 0.056, 0.0, DH_A[1], 0.138),
    _capsule_z("forearm_link_0", "forearm_link", 0.05, 0.007, 0.138),
    _capsule_x("forearm_link_1", "forearm_link", 0.045, 0.0, DH_A[2], 0.007),
    _capsule_z("wrist_1_link_0", "wrist_1_link", 0.045, 0.007, DH_D[3]),
    _capsule_z("wrist_2_link_0", "wrist_2_link", 0.045, 0.0, DH_D[4] - 0.045),
    _capsule_z("wrist_3_link_0", "wrist_3_link", 0.04, 0.0, DH_D[5] - 0.04),
)


# --- Two-finger parallel gripper on the flange --------------------------------------------------------------
class GripperSpec(NamedTuple):
    """Parallel gripper, in the flange frame [m]. The palm is a box from the flange to ``palm_depth``; two
    finger boxes hang below it, ``finger_length`` long, and slide along +-Y_E, each ``q`` in
    [0, ``max_opening``/2] from the centre (the gap between the inner faces is 2 q)."""

    palm_half: tuple[float, float, float] = (0.03, 0.068, 0.03)
    palm_depth: float = 0.06
    finger_length: float = 0.085
    finger_width: float = 0.02  # along X_E
    finger_thickness: float = 0.012  # along Y_E
    max_opening: float = 0.10
    max_force_n: float = 40.0
    mass_kg: float = 0.8


GRIPPER = GripperSpec()
FINGER_NAMES = ("finger_left", "finger_right")  # left slides along +Y_E, right along -Y_E
TCP_DEPTH_M = 0.02
TCP_OFFSET_M = GRIPPER.palm_depth + GRIPPER.finger_length - TCP_DEPTH_M
T_FLANGE_TCP = np.eye(4)
T_FLANGE_TCP[2, 3] = TCP_OFFSET_M


def finger_shapes(opening_m: float = GRIPPER.max_opening) -> tuple[Shape, Shape]:
    """The two finger boxes (link "flange") for a gap of ``opening_m`` [m] between their inner faces."""
    g = GRIPPER
    half = (g.finger_width / 2, g.finger_thickness / 2, g.finger_length / 2)
    y = opening_m / 2 + g.finger_thickness / 2
    z = g.palm_depth + g.finger_length / 2
    return (Shape("finger_left", "flange", "box", half, (0.0, y, z)),
            Shape("finger_right", "flange", "box", half, (0.0, -y, z)))


# --- Laser range finder on the wrist ---------------------------------------------------------------------
class LrfSpec(NamedTuple):
    """A line-scanning LRF (after the small URG class of the paper's ref. [1]): ``fov_rad`` wide scan,
    ``n_rays`` rays, ranges in [``range_min_m``, ``range_max_m``], gaussian range noise ``sigma_m``.
    ``body_half`` [m] is its housing box, centred ``body_offset_m`` behind the optical centre along -z."""

    fov_rad: float = math.radians(120.0)
    n_rays: int = 341
    range_min_m: float = 0.02
    range_max_m: float = 4.0
    sigma_m: float = 0.002
    body_half: tuple[float, float, float] = (0.02, 0.025, 0.025)
    body_offset_m: float = 0.025


LRF = LrfSpec()
T_FLANGE_LRF = np.eye(4)
T_FLANGE_LRF[:3, 3] = (-0.055, 0.0, 0.06)

_LRF_BODY_POS = (float(T_FLANGE_LRF[0, 3]), float(T_FLANGE_LRF[1, 3]),
                  float(T_FLANGE_LRF[2, 3]) - LRF.body_offset_m)
# The hand (fully open) as seen by collision checks: palm, two fingers, LRF housing, all on the flange.
HAND_SHAPES = (
    Shape("palm", "flange", "box", GRIPPER.palm_half, (0.0, 0.0, GRIPPER.palm_depth / 2)),
    *finger_shapes(),
    Shape("lrf", "flange", "box", LRF.body_half, _LRF_BODY_POS),
)


def lrf_ray_directions(n_rays: int = LRF.n_rays, fov_rad: float = LRF.fov_rad) -> np.ndarray:
    """Unit ray directions (n_rays, 3) in the ``lrf`` frame, scan angle from -fov/2 to +fov/2."""
    th = np.linspace(-fov_rad / 2, fov_rad / 2, n_rays)
    return np.column_stack([np.zeros_like(th), np.sin(th), np.cos(th)])
