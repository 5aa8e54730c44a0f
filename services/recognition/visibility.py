"""The paper's visibility rule (Eq. 2) and the paper's error (Eq. 1).

Eq. 2: a model point q_i with outward normal n_i is used when the angle theta_i between v_i (from the view
point to q_i) and n_i is in (pi/2, pi], i.e. v_i . n_i < 0 — the face looks back at the sensor. With several
views, a point is used when it faces at least one of them. Recomputed whenever the pose changes.

Eq. 1: e = (1/N) sum_i |p_k(i) - q_i| over the N used model points, p_k(i) the nearest measured point [m];
reported in mm.
"""

from __future__ import annotations

import numpy as np

from services.recognition.nn import Index, row_norms

__all__ = ["eq1_error_mm", "facing_angle_rad", "visible_mask"]


def facing_angle_rad(points: np.ndarray, normals: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """theta_i of Eq. 2 [rad] for (N, 3) points and normals (base frame) seen from one viewpoint [m]."""
    v = points - np.asarray(viewpoint, dtype=float)
    c = np.einsum("ij,ij->i", v, normals) / (row_norms(v) * row_norms(normals))
    return np.arccos(np.clip(c, -1.0, 1.0))


def visible_mask(points: np.ndarray, normals: np.ndarray, viewpoints: np.ndarray) -> np.ndarray:
    """Eq. 2 over several viewpoints (V, 3): True where theta_i > pi/2 for at least one of them."""
    vps = np.asarray(viewpoints, dtype=float).reshape(-1, 3)
    if len(vps) == 0:
        return np.ones(len(points), bool)
    # v . n < 0  <=>  theta > pi/2; (N, V) at once
    dots = np.einsum("ij,ij->i", points, normals)[:, None] - normals @ vps.T
    return (dots < 0).any(axis=1)


def eq1_error_mm(model_points: np.ndarray, scene: Index) -> float:
    """Eq. 1: mean distance from each used model point (base frame) to its nearest measured point [mm]."""
    if len(model_points) == 0 or len(scene) == 0:
        return float("inf")
    _, d = scene.nearest(model_points)
    return float(d.mean() * 1000.0)
