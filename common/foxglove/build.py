"""Building Foxglove messages from binpick values: stamps, poses, colours, point clouds, scene entities and the
primitives of a part, a robot shape or a bin wall. Lengths [m], frames named as on /tf ("base_link" is the
robot base, the frame every binpick pose and point is in)."""

from __future__ import annotations

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    PointCloud,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)

from common.parts import CylinderModel, MeshModel, ObjectModel
from common.parts.lookup import part_model
from common.robot import Shape
from common.se3 import make_T, matrix_to_quat_wxyz, quat_wxyz_to_matrix

__all__ = ["BASE_FRAME", "color", "deletions", "entity", "part_model", "part_primitives", "point_cloud", "points3",
           "pose", "shape_primitives", "stamp", "text", "translation_rotation", "update"]

BASE_FRAME = "base_link"
_XYZ = [PackedElementField(name=n, offset=4 * i, type=PackedElementFieldNumericType.Float32)
        for i, n in enumerate("xyz")]


def stamp(ns: int) -> Timestamp:
    return Timestamp(int(ns) // 1_000_000_000, int(ns) % 1_000_000_000)


def translation_rotation(T: np.ndarray) -> tuple[Vector3, Quaternion]:
    """A 4x4 transform's translation and rotation as Foxglove values."""
    w, x, y, z = matrix_to_quat_wxyz(np.asarray(T)[:3, :3])
    t = np.asarray(T)[:3, 3]
    return (Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
            Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)))


def pose(T: np.ndarray) -> Pose:
    """A 4x4 transform as a Foxglove pose."""
    t, q = translation_rotation(T)
    return Pose(position=t, orientation=q)


def color(rgb: tuple[int, int, int], a: float = 1.0) -> Color:
    """A 0-255 RGB colour (``common.palette``) with alpha ``a`` in 0-1."""
    return Color(r=rgb[0] / 255, g=rgb[1] / 255, b=rgb[2] / 255, a=a)


def points3(P: np.ndarray) -> list[Point3]:
    return [Point3(x=x, y=y, z=z) for x, y, z in np.asarray(P, dtype=float).tolist()]


def point_cloud(points: np.ndarray, ns: int, frame: str = BASE_FRAME) -> PointCloud:
    """(N, 3) points as packed float32 x, y, z."""
    data = np.ascontiguousarray(np.asarray(points, dtype="<f4").reshape(-1, 3)).tobytes()
    return PointCloud(timestamp=stamp(ns), frame_id=frame, pose=pose(np.eye(4)), point_stride=12, fields=_XYZ,
                      data=data)


def text(T: np.ndarray, label: str, rgb: tuple[int, int, int] = (255, 255, 255)) -> TextPrimitive:
    """A billboard label at ``T``'s origin (12 px, constant on screen)."""
    return TextPrimitive(pose=pose(T), billboard=True, font_size=12.0, scale_invariant=True, color=color(rgb),
                         text=label)


def entity(id: str, ns: int, frame: str = BASE_FRAME, frame_locked: bool = False, **primitives) -> SceneEntity:
    """A scene entity of ``primitives`` (``cubes=[...]``, ``lines=[...]``...) in ``frame``."""
    return SceneEntity(timestamp=stamp(ns), frame_id=frame, id=id, frame_locked=frame_locked, **primitives)


def deletions(ids, ns: int) -> list[SceneEntityDeletion]:
    return [SceneEntityDeletion(timestamp=stamp(ns), type=SceneEntityDeletionType.MatchingId, id=i) for i in ids]


def update(entities=(), deleted=(), ns: int = 0) -> SceneUpdate:
    return SceneUpdate(deletions=deletions(deleted, ns), entities=list(entities))


def part_primitives(model: ObjectModel | None, T: np.ndarray, rgb: tuple[int, int, int],
                    a: float = 1.0) -> dict[str, list]:
    """A part at ``T`` (model frame: centred, long axis on z): a cylinder, a box (square pillar) or its
    triangles (a mesh); an unknown part (None) as a 40 mm cube."""
    c = color(rgb, a)
    if isinstance(model, CylinderModel):
        d = 2 * model.radius_m
        return {"cylinders": [CylinderPrimitive(pose=pose(T), size=Vector3(x=d, y=d, z=model.length_m),
                                                bottom_scale=1.0, top_scale=1.0, color=c)]}
    if isinstance(model, MeshModel):
        tri = model.vertices[model.triangles.reshape(-1)]
        return {"triangles": [TriangleListPrimitive(pose=pose(T), points=points3(tri), color=c)]}
    hx, hy, hz = model.half_extents_m if model is not None else (0.02, 0.02, 0.02)
    return {"cubes": [CubePrimitive(pose=pose(T), size=Vector3(x=2 * hx, y=2 * hy, z=2 * hz), color=c)]}


def shape_primitives(shapes: list[Shape], T_base_link: np.ndarray, rgb: tuple[int, int, int],
                     a: float = 1.0) -> dict[str, list]:
    """Robot collision shapes (``common.robot.Shape``, in their link's frame) with the link at ``T_base_link``:
    boxes as cubes, cylinders, capsules as a cylinder and two spheres."""
    c = color(rgb, a)
    out: dict[str, list] = {"cubes": [], "cylinders": [], "spheres": []}
    for s in shapes:
        T = T_base_link @ make_T(quat_wxyz_to_matrix(np.asarray(s.quat_wxyz, dtype=float)), np.asarray(s.pos))
        if s.kind == "box":
            out["cubes"].append(CubePrimitive(pose=pose(T), size=Vector3(x=2 * s.size[0], y=2 * s.size[1],
                                                                        z=2 * s.size[2]), color=c))
            continue
        r, half = s.size
        out["cylinders"].append(CylinderPrimitive(pose=pose(T), size=Vector3(x=2 * r, y=2 * r, z=2 * half),
                                                  bottom_scale=1.0, top_scale=1.0, color=c))
        if s.kind == "capsule":
            for end in (-half, half):
                out["spheres"].append(SpherePrimitive(pose=pose(T @ make_T(t=np.array([0.0, 0.0, end]))),
                                                      size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=c))
    return {k: v for k, v in out.items() if v}
