"""The hand's starting orientation from the grasp axis (the paper's Fig. 7), and the grasp axis in base.

Fig. 7: (a) X_E is made parallel to the axis direction Z; (b) the point on the closest circumference is
sought — closest to ``reference_point_m`` (by default the TCP at the waiting posture, above the pile, so a
lying object is first approached from above); (c) Z_E is made equal to C, the direction from that point to
the axis. Y_E = Z_E x X_E, along which the fingers close. The TCP sits on the axis (``common.robot``: the
axis of a grasped object lies at the TCP).

A square pillar has no circumference: (b) becomes the face whose outward normal points most toward the
reference, and Z_E its inward normal, so the fingers close across the adjacent pair of faces. Its other
face turns (multiples of 2 pi / z_order about the axis) give the grasps across either pair of faces. A mesh
part with a declared axis is not snapped (its faces need not lie so about the axis): its roll pattern sweeps.
Lengths [m], angles [rad].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.parts import MeshModel, ObjectModel

__all__ = ["AxisFrame", "axis_frame", "rot_stack_x", "rot_stack_y", "rot_stack_z"]


class AxisFrame(NamedTuple):
    """The grasp axis in base: the line ``origin + s * direction`` for s in ``span`` [m], and the hand's
    starting rotation ``R0`` (columns X_E, Y_E, Z_E in base) per Fig. 7; ``turn_rad`` is the symmetry turn
    between face turns (0: continuous, the roll pattern sweeps freely)."""

    origin: np.ndarray
    direction: np.ndarray
    span: tuple[float, float]
    R0: np.ndarray
    turn_rad: float
    n_turns: int


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else None


def _perp(v: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    return _unit(v - (v @ d) * d)


def axis_frame(model: ObjectModel, T_base_object: np.ndarray, reference_point_m: np.ndarray) -> AxisFrame:
    """The grasp axis of ``model`` at ``T_base_object`` and the hand's starting rotation (Fig. 7)."""
    ax = model.grasp_axis
    R_obj, t_obj = T_base_object[:3, :3], T_base_object[:3, 3]
    o = R_obj @ np.asarray(ax.origin_m, dtype=float) + t_obj
    d = R_obj @ np.asarray(ax.direction, dtype=float)
    d = d / np.linalg.norm(d)
    ref = np.asarray(reference_point_m, dtype=float)
    # C: from the closest point on the circumference toward the axis, i.e. from the reference toward the axis.
    c = _perp(o - ref, d)
    if c is None:  # the reference lies on the axis: approach from above, else along base x
        c = _perp(np.array([0.0, 0.0, -1.0]), d)
        if c is None:
            c = _perp(np.array([1.0, 0.0, 0.0]), d)
    sym = model.symmetry
    # a mesh part's faces need not lie at multiples of 2 pi / z_order about its declared axis: its roll
    # pattern sweeps instead (and its widths are measured on the mesh)
    if not sym.continuous_z and sym.z_order > 1 and not isinstance(model, MeshModel):
        # Snap C to the inward normal of the face that faces the reference most.
        normals = [R_obj @ np.array([np.cos(a), np.sin(a), 0.0])
                   for a in 2 * np.pi * np.arange(sym.z_order) / sym.z_order]
        best = max(normals, key=lambda n: float(n @ -c))
        c = _perp(-best, d)
        turn, n_turns = 2 * np.pi / sym.z_order, sym.z_order
    else:
        turn, n_turns = 0.0, 1
    R0 = np.column_stack([d, np.cross(c, d), c])
    return AxisFrame(o, d, (float(ax.span_m[0]), float(ax.span_m[1])), R0, float(turn), n_turns)


def rot_stack_x(a: np.ndarray) -> np.ndarray:
    """Rotations about x by angles ``a`` (N,) [rad], (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = c, -s, s, c
    return R


def rot_stack_y(a: np.ndarray) -> np.ndarray:
    """Rotations about y by angles ``a`` (N,) [rad], (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 1, 1] = 1.0
    R[:, 0, 0], R[:, 0, 2], R[:, 2, 0], R[:, 2, 2] = c, s, -s, c
    return R


def rot_stack_z(a: np.ndarray) -> np.ndarray:
    """Rotations about z by angles ``a`` (N,) [rad], (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 2, 2] = 1.0
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1] = c, -s, s, c
    return R
