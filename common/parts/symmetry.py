"""Object symmetry and the canonical representative of a pose under it."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from common.se3 import validate_transform

__all__ = ["NO_SYMMETRY", "Symmetry", "canonical_pose"]


class Symmetry(NamedTuple):
    """Rotations mapping the model onto itself: ``continuous_z`` (any roll about z), else ``z_order``
    discrete turns of 2*pi/z_order about z; ``flip``: the half turn about x (end-for-end)."""

    continuous_z: bool
    z_order: int
    flip: bool


NO_SYMMETRY = Symmetry(False, 1, False)


def canonical_pose(T: np.ndarray, sym: Symmetry) -> np.ndarray:
    """Representative of T's symmetry class.

    Rule: (1) with ``flip``, z is turned so that it points up (base z >= 0; ties broken by x, then y);
    (2) with ``continuous_z``, x is the unit vector perpendicular to z nearest to base +x (base +y if z is
    along base x); (3) with ``z_order`` n > 1, x is the turn whose x axis is nearest to the reference
    ``r = (0.01, 0.001, 1)`` (up, then +x: a lying pillar gets a face normal pointing up).
    """
    T = validate_transform(T, "T_base_object").copy()
    R = T[:3, :3]
    if sym.flip:
        z = R[:, 2]
        key = next((c for c in z[::-1] if abs(c) > 1e-12), 1.0)
        if key < 0:
            R = R @ np.diag([1.0, -1.0, -1.0])
    z = R[:, 2]
    if sym.continuous_z:
        ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = ref - (ref @ z) * z
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
    elif sym.z_order > 1:
        r = np.array([0.01, 0.001, 1.0])
        best, best_s = R, -np.inf
        for k in range(sym.z_order):
            a = 2 * math.pi * k / sym.z_order
            c, s = math.cos(a), math.sin(a)
            Rk = R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            if Rk[:, 0] @ r > best_s + 1e-12:
                best, best_s = Rk, Rk[:, 0] @ r
        R = best
    T[:3, :3] = R
    return T
