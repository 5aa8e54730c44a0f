"""Per-candidate grip geometry: the object's width between the fingers, the finger opening, too-wide culls.

The fingers close along Y_E through the TCP, which sits on the grasp axis. For the primitives the width is
that of the object along this line, taken as the infinite prism of its cross-section (ignoring the end caps,
so the width and the opening err on the wide side near the ends): a cylinder 2 r / |sin(Y_E, axis)|, a
box-like model the exit of the line from its x-y faces. For a mesh part it is measured on the mesh under the
finger pads (``mesh_grip.pads``: twice the larger reach of the contacts from the TCP, the fingers closing
symmetrically), or taken from its grasp set; a mesh candidate is also refused when a pad would touch
nothing, less than ``min_patch_m2`` of the part, or a surface inclined beyond the friction cone
(``no_grip``), or when the part lies where a finger is at the opening (``hand_target``). The whole hand at
the grasp and along the approach then meets the target's convex pieces in the search's fcl stage, as any
candidate does. Lengths [m].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from common.parts import CylinderModel, MeshModel, ObjectModel
from common.robot import GRIPPER
from common.se3 import inv
from services.grasp.config import AntipodalConfig, HandConfig
from services.grasp.mesh_grip import pads, part_shape

__all__ = ["IN_PART", "NO_GRIP", "OK", "Grip", "grip_geometry", "is_mesh"]

OK, NO_GRIP, IN_PART = 0, 1, 2  # ``Grip.refused`` codes


class Grip(NamedTuple):
    """Per candidate (N,): ``width`` [m] of the object between the fingers, ``opening`` [m] of the fingers
    while approaching (the gripper's maximum, or with ``opening='fit'`` the width plus the clearance
    rounded up to the quantum, capped at the maximum), ``too_wide`` (no room for the fingers, or a round
    section cut more obliquely than ``max_oblique_ratio_round``); for a mesh part ``refused`` (N,) (``OK``,
    ``NO_GRIP``, ``IN_PART``) with a ``detail`` (N,) each, else None."""

    width: np.ndarray
    opening: np.ndarray
    too_wide: np.ndarray
    refused: np.ndarray | None = None
    detail: list[str] | None = None


def is_mesh(model: ObjectModel) -> bool:
    """Whether the model is a mesh part (measured on its mesh, with a grasp set of its own)."""
    return isinstance(model, MeshModel)


def _openings(width: np.ndarray, cfg: HandConfig) -> np.ndarray:
    need = width + 2 * cfg.clearance_m
    q = cfg.opening_quantum_m
    opening = np.minimum(np.ceil(need / q - 1e-9) * q, GRIPPER.max_opening)
    if cfg.opening == "max":
        opening = np.full(len(width), GRIPPER.max_opening)
    return opening


def grip_geometry(model: ObjectModel, T_base_object: np.ndarray, T_base_tcp: np.ndarray, cfg: HandConfig,
                  mesh: AntipodalConfig | None = None, width_m: np.ndarray | None = None) -> Grip:
    """Width, opening and the too-wide mask of candidates ``T_base_tcp`` (N, 4, 4) on the target. A mesh
    part: ``width_m`` (N,) the known widths (its grasp set's; NaN: measure)."""
    if is_mesh(model):
        return _mesh_grip(model, T_base_object, T_base_tcp, cfg, mesh or AntipodalConfig(), width_m)
    y = T_base_tcp[:, :3, 1] @ T_base_object[:3, :3]  # Y_E in the object frame, (N, 3)
    if isinstance(model, CylinderModel):
        sin = np.sqrt(np.clip(1.0 - y[:, 2] ** 2, 0.0, 1.0))
        width = 2 * model.radius_m / np.maximum(sin, 1e-9)
    else:
        hx, hy, _ = model.half_extents_m
        with np.errstate(divide="ignore"):
            t = np.minimum(hx / np.abs(y[:, 0]), hy / np.abs(y[:, 1]))
        width = 2 * t
    opening = _openings(width, cfg)
    too_wide = width + 2 * cfg.min_clearance_m > GRIPPER.max_opening
    if isinstance(model, CylinderModel):  # across an ellipse the contact normals are not opposed: slips
        too_wide |= width > cfg.max_oblique_ratio_round * 2 * model.radius_m
    return Grip(width, opening, too_wide)


def _mesh_grip(model: ObjectModel, T_base_object: np.ndarray, T_base_tcp: np.ndarray, cfg: HandConfig,
               mesh: AntipodalConfig, width_m: np.ndarray | None) -> Grip:
    n = len(T_base_tcp)
    width = np.full(n, np.nan) if width_m is None else np.array(width_m, dtype=float)
    refused = np.full(n, OK)
    detail = [""] * n
    todo = np.flatnonzero(np.isnan(width))
    shape = part_shape(model)
    T = inv(np.asarray(T_base_object, dtype=float)) @ T_base_tcp[todo]  # the poses in the model frame
    pd = pads(shape, T, mesh.margin_m, mesh.pad_step_m, mesh.contact_tol_m, mesh.pad_inset_m)
    touch = np.isfinite(pd.reach).all(axis=1)
    width[todo] = np.where(touch, pd.width(), 0.0)
    opening = _openings(width, cfg)
    too_wide = width + 2 * cfg.min_clearance_m > GRIPPER.max_opening
    cone = math.atan(mesh.friction)
    names = ("finger_left", "finger_right")
    outer = opening[todo] / 2 + GRIPPER.finger_thickness + mesh.margin_m  # each finger's outer face, grown
    inside = pd.limit < outer[:, None]
    for m, i in enumerate(todo.tolist()):
        if too_wide[i]:
            continue
        if not touch[m]:
            side = names[int(np.argmin(np.isfinite(pd.reach[m])))]
            refused[i], detail[i] = NO_GRIP, f"{side} touches no part of the part"
        elif (pd.area[m] < mesh.min_patch_m2).any():
            k = int(pd.area[m].argmin())
            refused[i], detail[i] = NO_GRIP, (f"{names[k]} touches {pd.area[m, k] * 1e6:.0f} mm^2 of the part (under "
                                              f"{mesh.min_patch_m2 * 1e6:.0f})")
        elif not pd.deep[m].all():
            k = int(np.argmin(pd.deep[m]))
            refused[i], detail[i] = NO_GRIP, (f"{names[k]} meets the part only under its tip (it reaches under "
                                              f"{mesh.pad_inset_m * 1e3:.1f} mm up the finger)")
        elif (off := abs(pd.reach[m, 0] - pd.reach[m, 1]) / 2) > mesh.max_offcentre_m:
            refused[i], detail[i] = NO_GRIP, (f"the contacts are centred {off * 1e3:.0f} mm off the TCP (over "
                                              f"{mesh.max_offcentre_m * 1e3:.0f}): one finger pushes the part "
                                              "before the other touches")
        elif (pd.angle[m] > cone).any():
            k = int(pd.angle[m].argmax())
            refused[i], detail[i] = NO_GRIP, (f"{names[k]} meets a surface inclined "
                                              f"{math.degrees(pd.angle[m, k]):.0f} deg from the closing line "
                                              f"(friction cone {math.degrees(cone):.0f} deg)")
        elif inside[m].any():
            refused[i], detail[i] = IN_PART, f"{names[int(inside[m].argmax())]} enters the part at the opening"
    return Grip(width, opening, too_wide, refused, detail)
