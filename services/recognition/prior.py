"""Warm start from the previous scan's detections (``RecognizeRequest.prior``).

The paper re-recognises after every pick, and a pile barely changes between two scans. Each prior pose is a
first hypothesis for its own model (the other models get it through the usual swaps); it is fitted and
verified like any hypothesis, so the picked object, or one that moved away, simply fails. A verified prior
must also stay near where it was (an ICP that slid onto a neighbour is not the same object). The usual search
then seeds only on what the verified priors leave unexplained: connected patches of the search cloud large
enough to be an object (objects revealed under the picked one, or parts of the pile that moved).

Confirmed priors (``RecognizeRequest.confirm_prior``, ``confirm_priors``): a part that did not move keeps its
pose without a fit: its pose is verified as a fitted one is, and its Eq. 2 error e (the mean distance of its
visible model points to the nearest measured points) may rise by at most ``confirm_margin_mm`` over the e it
was detected with (a part that moved leaves its old pose's points unexplained); only the others are fitted
again. After a pick the cell keeps the cloud where nothing changed, so most of the pile is confirmed at
the cost of one evaluation each.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from services.recognition.nn import row_norms
from services.recognition.select import Candidate
from services.recognition.verify import deep_inside, evaluate
from services.recognition.visibility import visible_mask

__all__ = ["confirm_priors", "near_prior", "prior_starts", "residue_mask"]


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


def confirm_priors(prior: list[tuple[str, np.ndarray]], e_mm: list[float], models: dict, clouds: dict, scene, cfg,
                   rays) -> tuple[list[Candidate], list[tuple[str, np.ndarray]]]:
    """(confirmed candidates at their prior poses, the priors left to fit again). ``e_mm``: the Eq. 2 error
    each prior was detected with [mm]; ``cfg``: the search config (its inlier distance, verification bounds
    and ``confirm_margin_mm``); ``rays``: ``verify.ray_set``."""
    confirmed, rest = [], []
    for (mid, T), e_prev in zip(prior, e_mm, strict=True):
        if mid not in models:
            rest.append((mid, T))
            continue
        m, (mc, mf) = models[mid], clouds[mid]
        ev = evaluate(m, mc, T, scene.points, scene.normals, scene.origins, scene.viewpoints, cfg.inlier_dist_m,
                      rays, scene.env_points, cfg.support_spacing_factor, scene.index)
        q = mf.points @ T[:3, :3].T + T[:3, 3]
        vis = visible_mask(q, mf.normals @ T[:3, :3].T, scene.viewpoints)
        _, d = scene.full_index.nearest(q[vis]) if vis.any() else (None, np.zeros(0))
        e_now = float(d.mean() * 1e3) if len(d) else float("inf")
        if (e_now <= e_prev + cfg.confirm_margin_mm and ev.n_explained >= cfg.min_inliers
                and ev.support >= cfg.min_support and ev.see_through <= cfg.max_see_through):
            confirmed.append(Candidate(mid, T, ev.explained, ev.support, ev.see_through, ev.score))
        else:
            rest.append((mid, T))
    return confirmed, rest
