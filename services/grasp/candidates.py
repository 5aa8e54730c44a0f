"""Per-candidate grip geometry: the object's width between the fingers, the finger opening, too-wide culls.

The fingers close along Y_E through the TCP, which sits on the grasp axis. The width is that of the object
along this line, taken as the infinite prism of its cross-section (ignoring the end caps, so the width and
the opening err on the wide side near the ends): a cylinder 2 r / |sin(Y_E, axis)|, a box-like model the
exit of the line from its x-y faces. Lengths [m].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.parts import CylinderModel, ObjectModel
from common.robot import GRIPPER
from services.grasp.config import HandConfig

__all__ = ["Grip", "grip_geometry"]


class Grip(NamedTuple):
    """Per candidate (N,): ``width`` [m] of the object between the fingers, ``opening`` [m] of the fingers
    while approaching (the gripper's maximum, or with ``opening='fit'`` the width plus the clearance
    rounded up to the quantum, capped at the maximum), ``too_wide`` (no room for the fingers, or a round
    section cut more obliquely than ``max_oblique_ratio_round``)."""

    width: np.ndarray
    opening: np.ndarray
    too_wide: np.ndarray


def grip_geometry(model: ObjectModel, T_base_object: np.ndarray, T_base_tcp: np.ndarray,
                  cfg: HandConfig) -> Grip:
    """Width, opening and the too-wide mask of candidates ``T_base_tcp`` (N, 4, 4) on the target."""
    y = T_base_tcp[:, :3, 1] @ T_base_object[:3, :3]  # Y_E in the object frame, (N, 3)
    if isinstance(model, CylinderModel):
        sin = np.sqrt(np.clip(1.0 - y[:, 2] ** 2, 0.0, 1.0))
        width = 2 * model.radius_m / np.maximum(sin, 1e-9)
    else:
        hx, hy, _ = model.half_extents_m
        with np.errstate(divide="ignore"):
            t = np.minimum(hx / np.abs(y[:, 0]), hy / np.abs(y[:, 1]))
        width = 2 * t
    need = width + 2 * cfg.clearance_m
    q = cfg.opening_quantum_m
    opening = np.minimum(np.ceil(need / q - 1e-9) * q, GRIPPER.max_opening)
    if cfg.opening == "max":
        opening = np.full(len(width), GRIPPER.max_opening)
    too_wide = width + 2 * cfg.min_clearance_m > GRIPPER.max_opening
    if isinstance(model, CylinderModel):  # across an ellipse the contact normals are not opposed: slips
        too_wide |= width > cfg.max_oblique_ratio_round * 2 * model.radius_m
    return Grip(width, opening, too_wide)
