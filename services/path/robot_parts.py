"""The robot as collision parts for the path checker: arm capsules, the hand at a finger gap, a held object.

Built from ``common.robot`` (``ARM_SHAPES``, ``HAND_SHAPES``, ``finger_shapes``) as coal geometries, with a
batched numpy FK of every link frame. Link frames follow ``common.robot_chain``: link i has its origin at DH
frame i-1 and turns with q_i about its z; index 0 is ``base_link`` (fixed), 1..6 the arm links
(``LINK_NAMES``), 7 the ``flange`` (the hand and anything it holds).

Stand-in until ``common.collision.robot_check`` lands (it builds the same shapes into a pinocchio
GeometryModel); only the shape list and the FK live here.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.collision.convex import MIN_INRADIUS_M, shrink_depth
from common.collision.primitives import coal_geometry, obstacles_from_model
from common.parts import ConvexPiece, ObjectModel
from common.robot import ARM_SHAPES, HAND_SHAPES, LINK_NAMES, T_BASE_DH0, Shape, finger_shapes
from common.robot_chain import dh_fixed
from common.se3 import inv, make_T, quat_wxyz_to_matrix

__all__ = ["LINK_INDEX", "Part", "held_part", "held_parts", "link_poses", "part_poses", "robot_parts"]

LINK_INDEX = {"base_link": 0, **{name: i + 1 for i, name in enumerate(LINK_NAMES)}, "flange": 7}
_DH_FIXED = np.stack([dh_fixed(i) for i in range(6)])
_D_BEFORE = np.stack([np.asarray(T_BASE_DH0, dtype=float), *_DH_FIXED[:5]])  # the fixed part before each joint


class Part(NamedTuple):
    """A collision part: ``kind``/``size`` as ``common.robot.Shape`` (box half extents; capsule/cylinder
    (radius, half_length) on z) or "convex" (a held mesh part's piece: ``piece`` centred on its bounding box,
    whose half extents are ``size``); ``link`` its link index; ``T_link_part`` its centre frame in the link;
    ``radius_m`` its bounding sphere about the centre [m]; ``geom`` the coal geometry; ``table_slack_m``: how
    far [m] below the table plane the table test lets it reach (a held piece too thin to be shrunk by the whole
    held shrink is tested against the table as if it had been: by what it was not shrunk)."""

    name: str
    link: int
    kind: str
    size: tuple[float, ...]
    T_link_part: np.ndarray
    radius_m: float
    geom: object
    piece: ConvexPiece | None = None
    table_slack_m: float = 0.0


def _radius(kind: str, size: tuple[float, ...]) -> float:
    if kind == "box":
        return float(np.linalg.norm(size))
    if kind == "capsule":
        return float(size[0] + size[1])
    return float(np.hypot(size[0], size[1]))  # cylinder


def _part(s: Shape) -> Part:
    T = make_T(quat_wxyz_to_matrix(np.asarray(s.quat_wxyz)), np.asarray(s.pos, dtype=float))
    return Part(s.name, LINK_INDEX[s.link], s.kind, tuple(s.size), T, _radius(s.kind, s.size),
                coal_geometry(s.kind, s.size))


def robot_parts(opening_m: float, include_lrf: bool = True) -> list[Part]:
    """Arm capsules, palm, the two fingers at a gap of ``opening_m`` [m] and (optionally) the LRF housing."""
    return list(_robot_parts(round(float(opening_m), 6), include_lrf))


@lru_cache(maxsize=32)
def _robot_parts(opening_m: float, include_lrf: bool) -> tuple[Part, ...]:
    hand = [s for s in HAND_SHAPES if s.name == "palm" or (include_lrf and s.name == "lrf")]
    return tuple(_part(s) for s in (*ARM_SHAPES, *hand, *finger_shapes(opening_m)))


def held_part(model: ObjectModel, T_flange_object: np.ndarray, shrink_m: float, name: str) -> Part:
    """A grasped primitive (cylinder, square pillar) as a part of the flange, shrunk by ``shrink_m`` [m]
    (never below 1 mm); a mesh part has several (``held_parts``)."""
    parts = held_parts(model, T_flange_object, shrink_m, name)
    if len(parts) != 1:
        from common.errors import GeometryError

        raise GeometryError(f"held object '{name}' is {len(parts)} convex pieces; use held_parts")
    return parts[0]


def held_parts(model: ObjectModel, T_flange_object: np.ndarray, shrink_m: float, name: str) -> list[Part]:
    """The grasped object as parts of the flange, all named ``name``: a primitive as itself shrunk by
    ``shrink_m`` [m] (never below 1 mm a half size), a mesh part as its convex pieces shrunk by ``shrink_m``
    (exactly, never below an inscribed ball of 1 mm radius: ``common.collision.convex.grown_piece``). A piece
    thinner than that (a 5 mm leg lying on the table) gets the difference as its ``table_slack_m``: the table
    sees every piece as shrunk by ``shrink_m``, as it sees a primitive, so a thin part lying on the table can be
    lifted."""
    T = np.asarray(T_flange_object, dtype=float)
    if not model.convex_pieces:
        ob = obstacles_from_model(model, T, name)[0]
        size = tuple(max(1e-3, s - shrink_m) for s in ob.size)
        return [Part(name, 7, ob.kind, size, ob.T_base_obstacle, _radius(ob.kind, size),
                     coal_geometry(ob.kind, size))]
    out = []
    slack = [float(shrink_m) - shrink_depth(p, shrink_m, MIN_INRADIUS_M) for p in model.convex_pieces]
    for ob, extra in zip(obstacles_from_model(model, T, name, -float(shrink_m)), slack, strict=True):
        radius = float(np.linalg.norm(ob.piece.vertices, axis=1).max())
        out.append(Part(name, 7, "convex", ob.size, ob.T_base_obstacle, radius,
                        coal_geometry("convex", ob.size, ob.piece), ob.piece, extra))
    return out


def link_poses(Q: np.ndarray) -> np.ndarray:
    """T_base_link (N, 8, 4, 4) for configurations ``Q`` (N, 6) [rad]: base_link, the 6 links, flange. Each
    joint's fixed part and its Rz(q) are one matrix per sample (built column-wise: only the first two
    columns turn), so the chain is one product a link."""
    Q = np.asarray(Q, dtype=float).reshape(-1, 6)
    n = len(Q)
    c, s = np.cos(Q.T)[:, :, None], np.sin(Q.T)[:, :, None]  # (6, N, 1)
    M = np.empty((6, n, 4, 4))  # D_{i-1} @ Rz(q_i), D_{-1} = T_BASE_DH0
    d0, d1 = _D_BEFORE[:, None, :, 0], _D_BEFORE[:, None, :, 1]
    M[..., 0] = c * d0 + s * d1
    M[..., 1] = c * d1 - s * d0
    M[..., 2:] = _D_BEFORE[:, None, :, 2:]
    out = np.empty((n, 8, 4, 4))
    out[:, 0] = np.eye(4)
    out[:, 1] = M[0]
    for i in range(1, 6):
        np.matmul(out[:, i], M[i], out=out[:, i + 1])
    np.matmul(out[:, 6], _DH_FIXED[5], out=out[:, 7])
    return out


def part_poses(Q: np.ndarray, parts: list[Part]) -> np.ndarray:
    """T_base_part (N, P, 4, 4) of every part for configurations ``Q`` (N, 6) [rad]."""
    L = link_poses(Q)
    links = np.array([p.link for p in parts])
    T_lp = np.stack([p.T_link_part for p in parts])
    return L[:, links] @ T_lp[None]


def flange_from_base(T_base_flange: np.ndarray, T_base_x: np.ndarray) -> np.ndarray:
    """T_flange_x from T_base_flange and T_base_x."""
    return inv(T_base_flange) @ T_base_x
