"""The robot as Foxglove draws it: the URDF with visuals (``common.robot``'s collision shapes on their links,
the hand on the flange; the generated URDF has kinematics only), and the links' transforms from the joint
angles, parent to child as the URDF's joints name them, for /tf."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np

from common.palette import HAND_COLOR, ROBOT_COLOR
from common.robot import ARM_SHAPES, HAND_SHAPES, JOINT_NAMES, LINK_NAMES, T_FLANGE_LRF, T_FLANGE_TCP, Shape
from common.robot_chain import T_PARENT_LINK, T_WRIST3_FLANGE, matrix_to_rpy
from common.robot_xml import robot_urdf
from common.se3 import matrix_to_quat_wxyz, quat_wxyz_to_matrix

__all__ = ["FIXED_FRAMES", "LINKS", "link_frames", "viewer_urdf"]

LINKS = ("base_link", *LINK_NAMES)
"""The arm's links from the base, each turned by the joint before it."""
FIXED_FRAMES = (("wrist_3_link", "flange", T_WRIST3_FLANGE), ("flange", "tcp", T_FLANGE_TCP),
                ("flange", "lrf", T_FLANGE_LRF))
"""(parent, child, T_parent_child) of the URDF's fixed joints."""


Frame = tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]
"""(parent, child, translation [m], rotation quat_wxyz) of the child in its parent."""


def _frame(parent: str, child: str, T: np.ndarray) -> Frame:
    return parent, child, tuple(float(x) for x in T[:3, 3]), tuple(float(x) for x in matrix_to_quat_wxyz(T[:3, :3]))


_ZERO = [_frame(LINKS[i], LINKS[i + 1], T_PARENT_LINK[i]) for i in range(len(JOINT_NAMES))]
_FIXED = [_frame(*f) for f in FIXED_FRAMES]


def link_frames(q) -> list[Frame]:
    """Every URDF joint's child in its parent at joint angles ``q`` [rad]: link i sits at T_PARENT_LINK[i] and
    turns by q_i about its own z (``common.robot_chain``), so its rotation is the fixed one times a turn about z
    (a quaternion product; the origin does not move). Mapping a joint state this way took ~90 us against ~950
    us converting each 4x4 product to a quaternion (the demo's 2179 joint states, shared machine)."""
    out = []
    for (parent, child, t, (w, x, y, z)), qi in zip(_ZERO, q, strict=True):
        c, s = math.cos(0.5 * qi), math.sin(0.5 * qi)
        out.append((parent, child, t, (w * c - z * s, x * c + y * s, y * c - x * s, z * c + w * s)))
    return out + _FIXED


def _f(x: float) -> str:
    return repr(float(x))


def _visuals(link: ET.Element, shapes: list[Shape], material: str) -> None:
    for s in shapes:
        R = quat_wxyz_to_matrix(np.asarray(s.quat_wxyz, dtype=float))
        pieces = []
        if s.kind == "box":
            pieces.append((np.asarray(s.pos), ("box", {"size": " ".join(_f(2 * h) for h in s.size)})))
        else:
            r, half = s.size
            pieces.append((np.asarray(s.pos), ("cylinder", {"radius": _f(r), "length": _f(2 * half)})))
            if s.kind == "capsule":  # URDF has no capsule: a cylinder and a sphere at each end
                for end in (-half, half):
                    pieces.append((np.asarray(s.pos) + R[:, 2] * end, ("sphere", {"radius": _f(r)})))
        for pos, (kind, attrs) in pieces:
            v = ET.SubElement(link, "visual", name=s.name)
            ET.SubElement(v, "origin", xyz=" ".join(_f(x) for x in pos),
                          rpy=" ".join(_f(a) for a in matrix_to_rpy(R)))
            ET.SubElement(ET.SubElement(v, "geometry"), kind, **attrs)
            ET.SubElement(v, "material", name=material)


@lru_cache(maxsize=1)
def viewer_urdf() -> str:
    """``common.robot_xml.robot_urdf()`` with a visual per collision shape (the fingers fully open), so a
    viewer's URDF layer draws the arm and hand; links and joints unchanged."""
    root = ET.fromstring(robot_urdf())
    for name, rgb in (("arm", ROBOT_COLOR), ("hand", HAND_COLOR)):
        m = ET.Element("material", name=name)
        ET.SubElement(m, "color", rgba=" ".join(_f(c / 255) for c in rgb) + " 1")
        root.insert(0, m)
    links = {e.get("name"): e for e in root.iter("link")}
    for link in LINKS:
        _visuals(links[link], [s for s in ARM_SHAPES if s.link == link], "arm")
    _visuals(links["flange"], list(HAND_SHAPES), "hand")
    return ET.tostring(root, encoding="unicode", xml_declaration=True)
