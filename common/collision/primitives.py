"""Collision primitives: robot ``Shape``s, fitted object models and bin walls as coal / python-fcl geometry.

An ``Obstacle`` is a named primitive placed in the robot ``base`` frame: fitted objects (named by object
id), bin walls (named by wall), anything else the cell knows exactly. A cylinder or a square pillar is one
exact primitive; a user mesh part is one "convex" obstacle per piece of its convex decomposition
(``common.collision.convex``), all named by the object id, so a concave part is its shape, not its box.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.collision.convex import centred_piece, coal_convex, distance, fcl_convex, grown_piece
from common.errors import GeometryError
from common.parts import ConvexPiece, CylinderModel, DegenerateSizeError, ObjectModel, SquarePillarModel
from common.robot import Shape
from common.se3 import make_T, quat_wxyz_to_matrix, validate_transform

__all__ = ["KINDS", "WALL_NAMES", "Obstacle", "bin_walls", "coal_geometry", "fcl_geometry", "obstacle_from_model",
           "obstacles_from_model", "points_in_primitive", "shape_T"]

KINDS = ("box", "capsule", "cylinder", "convex")


class Obstacle(NamedTuple):
    """A named primitive: ``kind`` "box" (size = half extents), "cylinder" or "capsule" (size = (radius,
    half_length), axis z), or "convex": ``piece`` (a ``ConvexPiece`` in the obstacle's frame, centred on its
    bounding box, whose half extents are ``size``: every box bound holds it); ``T_base_obstacle`` places its
    centre frame [m]."""

    name: str
    kind: str
    size: tuple[float, ...]
    T_base_obstacle: np.ndarray
    piece: ConvexPiece | None = None


def shape_T(s: Shape | Obstacle) -> np.ndarray:
    """The primitive's centre frame in its link (``Shape``) or in ``base`` (``Obstacle``)."""
    if isinstance(s, Obstacle):
        return s.T_base_obstacle
    return make_T(quat_wxyz_to_matrix(np.asarray(s.quat_wxyz)), np.asarray(s.pos))


def _check_size(kind: str, size: tuple[float, ...], piece: ConvexPiece | None = None) -> None:
    n = {"box": 3, "capsule": 2, "cylinder": 2, "convex": 3}.get(kind)
    if n is None:
        raise GeometryError(f"unknown primitive kind {kind!r}; valid: {', '.join(KINDS)}")
    if kind == "convex" and piece is None:
        raise GeometryError("a convex obstacle needs its piece (a ConvexPiece), got none")
    if len(size) != n:
        raise GeometryError(f"a {kind} needs {n} sizes [m], got {tuple(size)!r}")
    for name, v in zip(("size[0]", "size[1]", "size[2]"), size, strict=False):
        if not (np.isfinite(v) and v > 0):
            raise DegenerateSizeError(f"{kind} {name}", v)


def coal_geometry(kind: str, size: tuple[float, ...], piece: ConvexPiece | None = None):
    """A coal collision geometry (box sizes are half extents; coal wants full sides; a convex one is
    ``piece``'s hull)."""
    import coal

    _check_size(kind, size, piece)
    if kind == "convex":
        return coal_convex(piece)
    if kind == "box":
        return coal.Box(*(2 * np.asarray(size, dtype=float)))
    if kind == "capsule":
        return coal.Capsule(size[0], 2 * size[1])
    if kind == "cylinder":
        return coal.Cylinder(size[0], 2 * size[1])
    raise GeometryError(f"unknown primitive kind {kind!r}; valid: {', '.join(KINDS)}")


def fcl_geometry(kind: str, size: tuple[float, ...], piece: ConvexPiece | None = None):
    """A python-fcl collision geometry (box sizes are half extents; a convex one is ``piece``'s hull)."""
    import fcl

    _check_size(kind, size, piece)
    if kind == "convex":
        return fcl_convex(piece)
    if kind == "box":
        return fcl.Box(*(2 * np.asarray(size, dtype=float)))
    if kind == "capsule":
        return fcl.Capsule(size[0], 2 * size[1])
    if kind == "cylinder":
        return fcl.Cylinder(size[0], 2 * size[1])
    raise GeometryError(f"unknown primitive kind {kind!r}; valid: {', '.join(KINDS)}")


def obstacle_from_model(model: ObjectModel, T_base_object: np.ndarray, object_id: str,
                        margin_m: float = 0.0) -> Obstacle:
    """A primitive fitted object (cylinder, square pillar) as its exact primitive, grown by ``margin_m`` [m];
    ``GeometryError`` for any other model (a mesh part is several pieces: ``obstacles_from_model``)."""
    T = validate_transform(T_base_object, f"T_base_object of '{object_id}'")
    if isinstance(model, CylinderModel):
        return Obstacle(object_id, "cylinder", (model.radius_m + margin_m, model.length_m / 2 + margin_m), T)
    if isinstance(model, SquarePillarModel):
        return Obstacle(object_id, "box", tuple(h + margin_m for h in model.half_extents_m), T)
    raise GeometryError(f"object '{object_id}' (model '{model.model_id}') is not a cylinder or a square pillar: "
                        "it is one obstacle per convex piece (obstacles_from_model)")


def obstacles_from_model(model: ObjectModel, T_base_object: np.ndarray, object_id: str,
                         margin_m: float = 0.0) -> list[Obstacle]:
    """A fitted object as obstacles, all named ``object_id``: a primitive as its exact primitive; any other
    part (a user mesh) as one "convex" obstacle per convex piece (``model.convex_pieces``) grown by
    ``margin_m`` [m] (conservatively, ``convex.grown_piece``; a negative margin shrinks it)."""
    T = validate_transform(T_base_object, f"T_base_object of '{object_id}'")
    if isinstance(model, (CylinderModel, SquarePillarModel)):
        return [obstacle_from_model(model, T, object_id, margin_m)]
    pieces = model.convex_pieces
    if not pieces:
        raise GeometryError(f"object '{object_id}' (model '{model.model_id}') has no convex pieces to collide with")
    out = []
    for piece in pieces:
        c = centred_piece(grown_piece(piece, margin_m))
        Tc = T.copy()
        Tc[:3, 3] = T[:3, 3] + T[:3, :3] @ c.centre
        out.append(Obstacle(object_id, "convex", tuple(float(h) for h in c.half), Tc, c.piece))
    return out


# a BoxSpec's wall sides (near = -x, far = +x, left = +y, right = -y) -> the names ``bin_walls`` gives them
WALL_NAMES = {"near": "wall_-x", "far": "wall_+x", "left": "wall_+y", "right": "wall_-y"}


def bin_walls(centre_m: tuple[float, float, float], inner_x_m: float, inner_y_m: float, height_m: float,
              thickness_m: float = 0.01, floor_z_m: float = 0.0) -> list[Obstacle]:
    """The four walls of an axis-aligned bin standing on ``floor_z_m``, named "wall_+x", "wall_-x",
    "wall_+y", "wall_-y"; ``inner_*`` are inside dimensions [m]; ``centre_m`` gives the bin's x, y."""
    cx, cy = centre_m[0], centre_m[1]
    hz = height_m / 2
    z = floor_z_m + hz
    t2 = thickness_m / 2
    ox, oy = inner_x_m / 2 + t2, inner_y_m / 2 + t2
    hx, hy = inner_x_m / 2 + thickness_m, inner_y_m / 2 + thickness_m
    return [
        Obstacle("wall_+x", "box", (t2, hy, hz), make_T(t=np.array([cx + ox, cy, z]))),
        Obstacle("wall_-x", "box", (t2, hy, hz), make_T(t=np.array([cx - ox, cy, z]))),
        Obstacle("wall_+y", "box", (hx, t2, hz), make_T(t=np.array([cx, cy + oy, z]))),
        Obstacle("wall_-y", "box", (hx, t2, hz), make_T(t=np.array([cx, cy - oy, z]))),
    ]


def points_in_primitive(points: np.ndarray, kind: str, size: tuple[float, ...], T_base_shape: np.ndarray,
                        margin_m: float = 0.0, piece: ConvexPiece | None = None) -> np.ndarray:
    """Mask (N,) of ``points`` (N, 3) [m, base] inside the primitive grown by ``margin_m`` [m] (exact; a
    convex one's ``piece`` by its planes inside, by the distance to its triangles within the margin)."""
    R, t = T_base_shape[:3, :3], T_base_shape[:3, 3]
    local = (np.asarray(points, dtype=float) - t) @ R
    if kind == "convex":
        _check_size(kind, size, piece)
        return distance(piece, local) <= margin_m
    if kind == "box":
        return (np.abs(local) <= np.asarray(size) + margin_m).all(axis=1)
    r, h = size[0] + margin_m, size[1]
    if kind == "capsule":
        z = np.clip(local[:, 2], -h, h)
        return (local[:, 0] ** 2 + local[:, 1] ** 2 + (local[:, 2] - z) ** 2) <= r * r
    if kind == "cylinder":
        return (np.hypot(local[:, 0], local[:, 1]) <= r) & (np.abs(local[:, 2]) <= h + margin_m)
    raise GeometryError(f"unknown primitive kind {kind!r}; valid: {', '.join(KINDS)}")
