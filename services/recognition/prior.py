"""Warm start from the previous scan's detections (``RecognizeRequest.prior``).

The paper re-recognises after every pick, and a pile barely changes between two scans. Each prior pose is a
first hypothesis for its own model (the other models get it through the usual swaps); it is fitted and
verified like any hypothesis, so the picked object, or one that moved away, simply fails. A verified prior
must also stay near where it was (an ICP that slid onto a neighbour is not the same object). The usual search
then seeds only on what the verified priors leave unexplained: connected patches of the search cloud large
enough to be an object (objects revealed under the picked one, or parts of the pile that moved).
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from services.recognition.nn import row_norms
from services.recognition.select import Candidate
from services.recognition.verify import deep_inside

__all__ = ["near_prior", "prior_starts", "residue_mask"]


def prior_starts(prior: list[tuple[str, np.ndarray]], models: dict) -> list[tuple[str, np.ndarray]]:
    """(model id, T) starts: each prior pose for its own model, or for every requested model when its own
    is not requested."""
    out = []
    for mid, T in prior:
        out += [(mid, T)] if mid in models else [(m, T) for m in models]
    return out


def near_prior(c: Candidate, prior: list[tuple[str, np.ndarray]], dist_m: float = 0.02,
               angle_deg: float = 15.0) -> bool:
    """Is the fitted pose within ``dist_m`` [m] and ``angle_deg`` (axis, up to the flip) of some prior pose
    (of any model: a swap sits a difference of inradii off)?"""
    cos = np.cos(np.radians(angle_deg))
    return any(np.linalg.norm(c.T[:3, 3] - T[:3, 3]) < dist_m and abs(float(c.T[:3, 2] @ T[:3, 2])) > cos
               for _, T in prior)


def residue_mask(points: np.ndarray, fitted: list[Candidate], models: dict, clouds: dict, dist_m: float,
                 min_points: int, eps_m: float) -> np.ndarray:
    """Search points farther than ``dist_m`` [m] from every fitted surface and outside every fitted solid,
    kept only in connected pieces (``eps_m`` [m] apart) of at least ``min_points``."""
    free = np.ones(len(points), bool)
    for c in fitted:
        m, mc = models[c.model_id], clouds[c.model_id][0]
        near = np.flatnonzero(row_norms(points - c.T[:3, 3]) < m.bounding_radius_m + dist_m)
        pm = (points[near] - c.T[:3, 3]) @ c.T[:3, :3]
        _, d = mc.index.nearest(pm)
        free[near[(d < dist_m) | deep_inside(m, pm)]] = False
    idx = np.flatnonzero(free)
    if len(idx) < min_points:
        return np.zeros(len(points), bool)
    labels = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[idx]))
                        .cluster_dbscan(eps=eps_m, min_points=3))
    out = np.zeros(len(points), bool)
    if labels.max() >= 0:
        big = np.flatnonzero(np.bincount(labels[labels >= 0]) >= min_points)
        out[idx[np.isin(labels, big)]] = True
    return out
