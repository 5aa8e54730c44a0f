"""Drawing helpers shared by the mappings: objects, the hand, the arm (pure Rerun calls, no I/O)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import rerun as rr

from common.parts import CylinderModel, MeshModel
from common.parts.lookup import part_model
from common.robot import ARM_SHAPES, HAND_SHAPES, Shape
from common.se3 import matrix_to_quat_wxyz

__all__ = ["arm_link_poses", "clear_hand", "clear_object", "draw_hand", "draw_object", "log_robot_geometry",
           "rr_quat"]


def rr_quat(R: np.ndarray) -> rr.Quaternion:
    w, x, y, z = matrix_to_quat_wxyz(R)
    return rr.Quaternion(xyzw=[x, y, z, w])


def _empty(kind: str):
    """An archetype of ``kind`` with nothing in it: what replaces a shape of another kind at an entity (a
    flat ``Clear`` at the same instant as the new shape would hide the new one as well)."""
    if kind == "cylinder":
        return rr.Cylinders3D(lengths=[], radii=[])
    if kind == "box":
        return rr.Boxes3D(half_sizes=[])
    return rr.Mesh3D(vertex_positions=np.zeros((0, 3), np.float32))


def draw_object(rec: rr.RecordingStream, entity: str, model_id: str, T: np.ndarray,
                color: tuple[int, int, int], label: str = "", spec: dict | None = None,
                shown: dict[str, tuple] | None = None) -> None:
    """A part at ``T`` (model frame: centred, long axis on z): a cylinder, a box (square pillar; an unknown
    part as a 40 mm cube) or its mesh. ``spec``: the part as a request carried it (else the default
    catalogue's). ``shown`` (entity -> (shape, model id, colour) drawn there, kept by the caller between
    messages): a mesh is logged once in its own frame and then only moved by its entity's transform (a pile
    of user parts would otherwise write its triangles ten times a second), and a shape of another kind is
    emptied."""
    shown = {} if shown is None else shown
    model = part_model(model_id, spec)
    shape = "cylinder" if isinstance(model, CylinderModel) else "mesh" if isinstance(model, MeshModel) else "box"
    before, now = shown.get(entity), (shape, model_id, tuple(color))
    shown[entity] = now
    if before is not None and before[0] != shape:
        rec.log(entity, _empty(before[0]))
        if before[0] == "mesh":
            rec.log(entity, rr.Transform3D(translation=[0.0, 0.0, 0.0]))
            rec.log(f"{entity}/label", rr.Clear(recursive=False))
    q, c = rr_quat(T[:3, :3]), T[:3, 3]
    labels = [label] if label else None
    if shape == "cylinder":
        rec.log(entity, rr.Cylinders3D(lengths=[model.length_m], radii=[model.radius_m], centers=[c],
                                       quaternions=[q], colors=[color], labels=labels))
    elif shape == "mesh":
        if before != now:
            rec.log(entity, rr.Mesh3D(vertex_positions=model.vertices.astype(np.float32),
                                      triangle_indices=model.triangles.astype(np.uint32), albedo_factor=color))
        rec.log(entity, rr.Transform3D(translation=c, quaternion=q))
        # Mesh3D has no labels: the label on a point at the part's origin, in the part's frame
        rec.log(f"{entity}/label", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.0005, colors=[color], labels=labels))
    else:
        half = list(model.half_extents_m) if model is not None else [0.02] * 3
        rec.log(entity, rr.Boxes3D(half_sizes=[half], centers=[c], quaternions=[q], colors=[color],
                                   labels=labels))


def clear_object(rec: rr.RecordingStream, entity: str, shown: dict[str, tuple] | None = None) -> None:
    """Hide what ``draw_object`` drew at ``entity`` (flat clears: recursive ones are deprecated)."""
    before = (shown or {}).pop(entity, None)
    rec.log(entity, rr.Clear(recursive=False))
    if before is None or before[0] == "mesh":
        rec.log(f"{entity}/label", rr.Clear(recursive=False))


def _shape_archetype(s: Shape, color: tuple[int, int, int]):
    q = rr.Quaternion(xyzw=[s.quat_wxyz[1], s.quat_wxyz[2], s.quat_wxyz[3], s.quat_wxyz[0]])
    if s.kind == "box":
        return rr.Boxes3D(half_sizes=[s.size], centers=[s.pos], quaternions=[q], colors=[color])
    if s.kind == "capsule":
        r, half = s.size
        # Rerun capsules start at their origin and run along +z: shift the centre back by half the length
        R = np.asarray(rr_matrix(s.quat_wxyz))
        start = np.asarray(s.pos) - R[:, 2] * half
        return rr.Capsules3D(lengths=[2 * half], radii=[r], translations=[start], quaternions=[q], colors=[color])
    r, half = s.size
    return rr.Cylinders3D(lengths=[2 * half], radii=[r], centers=[s.pos], quaternions=[q], colors=[color])


def rr_matrix(quat_wxyz) -> np.ndarray:
    from common.se3 import quat_wxyz_to_matrix

    return quat_wxyz_to_matrix(np.asarray(quat_wxyz))


def log_robot_geometry(rec: rr.RecordingStream, root: str = "world/robot") -> None:
    """The arm's and hand's collision shapes as static children of per-link entities."""
    for s in ARM_SHAPES:
        rec.log(f"{root}/{s.link}/{s.name}", _shape_archetype(s, (150, 160, 175)), static=True)
    for s in HAND_SHAPES:
        rec.log(f"{root}/flange/{s.name}", _shape_archetype(s, (90, 110, 140)), static=True)


@lru_cache(maxsize=1)
def _pin():
    import pinocchio as pin

    from common.kinematics import pin_model

    model = pin_model()
    return pin, model, model.createData()


def arm_link_poses(q: np.ndarray) -> dict[str, np.ndarray]:
    """T_base_<link> for the arm's links and the flange, one FK pass."""
    pin, model, data = _pin()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(model, data)
    links = {s.link for s in ARM_SHAPES} | {"flange"}
    return {f.name: data.oMf[i].homogeneous.copy() for i, f in enumerate(model.frames) if f.name in links}


def draw_hand(rec: rr.RecordingStream, entity: str, T_base_tcp: np.ndarray, color: tuple[int, int, int],
              opening_m: float | None = None) -> None:
    """The hand (palm, fingers, LRF housing) with its TCP at ``T_base_tcp``."""
    from common.robot import T_FLANGE_TCP, finger_shapes
    from common.se3 import inv

    T_base_flange = T_base_tcp @ inv(T_FLANGE_TCP)
    shapes = list(HAND_SHAPES)
    if opening_m is not None:
        shapes = [s for s in shapes if not s.name.startswith("finger")] + list(finger_shapes(opening_m))
    rec.log(entity, rr.Transform3D(translation=T_base_flange[:3, 3], quaternion=rr_quat(T_base_flange[:3, :3])))
    for s in shapes:
        rec.log(f"{entity}/{s.name}", _shape_archetype(s, color))


def clear_hand(rec: rr.RecordingStream, entity: str) -> None:
    """Hide what ``draw_hand`` drew at ``entity``: each of its shapes (flat clears)."""
    from common.robot import finger_shapes

    for name in {s.name for s in HAND_SHAPES} | {s.name for s in finger_shapes(0.05)}:
        rec.log(f"{entity}/{name}", rr.Clear(recursive=False))
