"""MJCF (MuJoCo) and URDF (pinocchio) generated from ``common.robot``: no hand-kept copy.

MJCF, for the simulator: ``robot_mjcf()`` is a standalone model (robot on a floor); ``robot_mjcf_parts()``
returns the fragments to embed the robot in a world:
- ``worldbody``: the ``base_link`` body tree, for inside ``<worldbody>``;
- ``default``: a ``<default class="binpick_robot">`` block, for inside ``<default>``;
- ``actuator``, ``equality``, ``contact``: children of ``<actuator>``, ``<equality>``, ``<contact>``.
The host model must declare ``<compiler angle="radian"/>`` (joint ranges are radians) and should use
``<option cone="elliptic" impratio="10" integrator="implicitfast"/>`` for stable grasps (FIELD-NOTES).
Robot geoms are in geom group ``ROBOT_GEOM_GROUP`` (mask it out of LRF ray casts). Sites: ``tcp``, ``lrf``.
Actuators: one position servo per arm joint (named as the joint), ``gripper`` (a force-limited position
servo on the left finger's half-gap [m]; the right finger follows through a joint equality); bodies have
gravity compensation.

URDF, for pinocchio (``pin.buildModelFromXML``): the 6 arm joints, fixed frames ``flange``, ``tcp``, ``lrf``;
the fingers are not links of their own. Collision shapes are not in the URDF: the pinocchio
GeometryModel is built from the same ``Shape`` list (``common.collision.robot_check``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.robot import (
    ARM_SHAPES,
    BASE_MASS,
    EFFORT_LIMITS,
    GRIPPER,
    HAND_SHAPES,
    JOINT_NAMES,
    LINK_MASSES,
    LINK_NAMES,
    Q_LOWER,
    Q_UPPER,
    T_FLANGE_LRF,
    TCP_OFFSET_M,
    VEL_LIMITS,
    Shape,
)
from common.robot_chain import T_PARENT_LINK, T_WRIST3_FLANGE, matrix_to_rpy
from common.se3 import matrix_to_quat_wxyz

__all__ = ["ACTUATOR_NAMES", "GRIPPER_ACTUATOR", "ROBOT_GEOM_GROUP", "MjcfParts", "robot_mjcf",
           "robot_mjcf_parts", "robot_urdf"]

ROBOT_GEOM_GROUP = 2
ACTUATOR_NAMES = JOINT_NAMES
GRIPPER_ACTUATOR = "gripper"
_KP = (4000.0, 4000.0, 3000.0, 500.0, 500.0, 300.0)  # servo stiffness [N m / rad]
_KV = (300.0, 300.0, 200.0, 30.0, 30.0, 20.0)  # servo damping [N m s / rad]


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


class MjcfParts(NamedTuple):
    """Fragments of MJCF for embedding the robot (see the module docstring)."""

    default: str
    worldbody: str
    actuator: str
    equality: str
    contact: str


def _mj_geom(s: Shape, mass: float) -> str:
    t = {"capsule": "capsule", "box": "box", "cylinder": "cylinder"}[s.kind]
    return (f'<geom name="{s.name}" type="{t}" size="{_v(s.size)}" pos="{_v(s.pos)}" '
            f'quat="{_v(s.quat_wxyz)}" mass="{_f(mass)}"/>')


def _geoms_of(link: str, mass: float) -> list[str]:
    shapes = [s for s in ARM_SHAPES if s.link == link]
    return [_mj_geom(s, mass / len(shapes)) for s in shapes]


def _pose_attrs(T: np.ndarray) -> str:
    return f'pos="{_v(T[:3, 3])}" quat="{_v(matrix_to_quat_wxyz(T[:3, :3]))}"'


def robot_mjcf_parts(base_pos=(0.0, 0.0, 0.0), base_quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> MjcfParts:
    """The robot's MJCF fragments, its base placed at ``base_pos`` [m] / ``base_quat_wxyz`` in the world."""
    g = GRIPPER
    default = ('<default class="binpick_robot">'
               '<joint damping="2" armature="0.1"/>'
               f'<geom group="{ROBOT_GEOM_GROUP}" contype="1" conaffinity="1" condim="4" '
               'solref="0.004 1" friction="1 0.005 0.0001" rgba="0.6 0.65 0.7 1"/>'
               '<site group="4" size="0.005"/></default>')
    hand = [_mj_geom(s, g.mass_kg * 0.7 if s.name == "palm" else 0.1) for s in HAND_SHAPES
            if not s.name.startswith("finger")]
    fingers = []
    for name, sign in (("finger_left", 1.0), ("finger_right", -1.0)):
        half = (g.finger_width / 2, g.finger_thickness / 2, g.finger_length / 2)
        pos = (0.0, sign * g.finger_thickness / 2, g.palm_depth + g.finger_length / 2)
        fingers.append(
            f'<body name="{name}" pos="{_v(pos)}" gravcomp="1">'
            f'<joint name="{name}_joint" type="slide" axis="0 {_f(sign)} 0" '
            f'range="0 {_f(g.max_opening / 2)}"/>'
            f'<geom name="{name}" type="box" size="{_v(half)}" mass="{_f(g.mass_kg * 0.15)}"/></body>')
    flange = (f'<body name="flange" pos="{_v(T_WRIST3_FLANGE[:3, 3])}" gravcomp="1">'
              + "".join(hand)
              + f'<site name="tcp" pos="0 0 {_f(TCP_OFFSET_M)}"/>'
              + f'<site name="lrf" {_pose_attrs(T_FLANGE_LRF)}/>'
              + "".join(fingers) + "</body>")
    inner = flange
    for i in range(5, -1, -1):
        inner = (f'<body name="{LINK_NAMES[i]}" {_pose_attrs(T_PARENT_LINK[i])} gravcomp="1">'
                 f'<joint name="{JOINT_NAMES[i]}" axis="0 0 1" range="{_f(Q_LOWER[i])} {_f(Q_UPPER[i])}" '
                 f'actuatorfrcrange="{_f(-EFFORT_LIMITS[i])} {_f(EFFORT_LIMITS[i])}"/>'
                 + "".join(_geoms_of(LINK_NAMES[i], LINK_MASSES[i])) + inner + "</body>")
    worldbody = (f'<body name="base_link" childclass="binpick_robot" pos="{_v(base_pos)}" '
                 f'quat="{_v(base_quat_wxyz)}">' + "".join(_geoms_of("base_link", BASE_MASS))
                 + inner + "</body>")
    actuator = "".join(
        f'<position name="{ACTUATOR_NAMES[i]}" joint="{JOINT_NAMES[i]}" kp="{_f(_KP[i])}" kv="{_f(_KV[i])}" '
        f'ctrlrange="{_f(Q_LOWER[i])} {_f(Q_UPPER[i])}" forcerange="{_f(-EFFORT_LIMITS[i])} '
        f'{_f(EFFORT_LIMITS[i])}"/>' for i in range(6))
    actuator += (f'<position name="{GRIPPER_ACTUATOR}" joint="finger_left_joint" kp="2000" kv="20" '
                 f'ctrlrange="0 {_f(g.max_opening / 2)}" '
                 f'forcerange="{_f(-g.max_force_n)} {_f(g.max_force_n)}"/>')
    equality = '<joint joint1="finger_right_joint" joint2="finger_left_joint" polycoef="0 1 0 0 0"/>'
    contact = ('<exclude body1="finger_left" body2="finger_right"/>'
               '<exclude body1="base_link" body2="shoulder_link"/>')
    return MjcfParts(default, worldbody, actuator, equality, contact)


def robot_mjcf(with_floor: bool = True) -> str:
    """A standalone MJCF model of the robot (optionally on a floor plane at z = 0)."""
    p = robot_mjcf_parts()
    floor = '<geom name="floor" type="plane" size="2 2 0.1"/>' if with_floor else ""
    return ('<mujoco model="binpick_ur5e">'
            '<compiler angle="radian" autolimits="true"/>'
            '<option cone="elliptic" impratio="10" integrator="implicitfast"/>'
            f"<default>{p.default}</default>"
            f"<worldbody>{floor}{p.worldbody}</worldbody>"
            f"<actuator>{p.actuator}</actuator><equality>{p.equality}</equality>"
            f"<contact>{p.contact}</contact></mujoco>")


def _urdf_origin(T: np.ndarray) -> str:
    return f'<origin xyz="{_v(T[:3, 3])}" rpy="{_v(matrix_to_rpy(T[:3, :3]))}"/>'


def _urdf_inertial(mass: float, r: float = 0.05) -> str:
    i = 0.5 * mass * r * r
    return (f'<inertial><mass value="{_f(mass)}"/><origin xyz="0 0 0" rpy="0 0 0"/>'
            f'<inertia ixx="{_f(i)}" ixy="0" ixz="0" iyy="{_f(i)}" iyz="0" izz="{_f(i)}"/></inertial>')


def robot_urdf() -> str:
    """The URDF of the arm and gripper (kinematics and inertials; the fingers are not separate links)."""
    links = ["base_link", *LINK_NAMES]
    masses = [BASE_MASS, *LINK_MASSES]
    out = ['<?xml version="1.0"?>', '<robot name="binpick_ur5e">']
    out += [f'<link name="{n}">{_urdf_inertial(m)}</link>' for n, m in zip(links, masses, strict=True)]
    for i in range(6):
        out.append(
            f'<joint name="{JOINT_NAMES[i]}" type="revolute"><parent link="{links[i]}"/>'
            f'<child link="{links[i + 1]}"/>{_urdf_origin(T_PARENT_LINK[i])}<axis xyz="0 0 1"/>'
            f'<limit lower="{_f(Q_LOWER[i])}" upper="{_f(Q_UPPER[i])}" effort="{_f(EFFORT_LIMITS[i])}" '
            f'velocity="{_f(VEL_LIMITS[i])}"/></joint>')
    fixed = [("flange", "wrist_3_link", T_WRIST3_FLANGE, GRIPPER.mass_kg)]
    T_tcp = np.eye(4)
    T_tcp[2, 3] = TCP_OFFSET_M
    fixed += [("tcp", "flange", T_tcp, 0.0), ("lrf", "flange", T_FLANGE_LRF, 0.0)]
    for name, parent, T, mass in fixed:
        body = _urdf_inertial(mass) if mass > 0 else ""
        out.append(f'<link name="{name}">{body}</link>')
        out.append(f'<joint name="{name}_joint" type="fixed"><parent link="{parent}"/><child link="{name}"/>'
                   f"{_urdf_origin(T)}</joint>")
    out.append("</robot>")
    return "\n".join(out)
