"""Joint refinement of the selected objects: each refitted on the measured points nearer to it than to any
other selected one (a neighbour's surface cannot pull a fit), after a search along its axis."""

from __future__ import annotations

import numpy as np

from common.parts import CylinderModel, SquarePillarModel
from services.recognition.axial import axial_search
from services.recognition.config import SearchConfig
from services.recognition.icp import refine
from services.recognition.nn import local_indices
from services.recognition.preprocess import Scene
from services.recognition.select import Candidate

__all__ = ["joint_refine"]


def joint_refine(chosen: list[Candidate], models: dict, clouds: dict, scene: Scene, cfg: SearchConfig,
                 rng: np.random.Generator, fixed: set[int] = frozenset()) -> list[Candidate]:
    """Refit every selected object on the measured points nearer to it than to any other selected object
    (so that a neighbour's surface cannot pull a fit), after a search along its axis (``axial``); those in
    ``fixed`` (their ``id``: confirmed priors) keep their poses."""
    own_full = _owners(chosen, models, clouds, scene.full_points, rng)
    own_search = _owners(chosen, models, clouds, scene.points, rng)
    out = []
    for k, c in enumerate(chosen):
        if id(c) in fixed:
            out.append(c)
            continue
        m, mc, mf = models[c.model_id], *clouds[c.model_id]
        mine = np.flatnonzero(own_search == k)
        T = c.T
        if len(mine) >= cfg.min_inliers:
            T = axial_search(m, mc, T, scene.points[mine], scene.normals[mine], cfg.inlier_dist_m)
        mine = np.flatnonzero(own_full == k)
        if len(mine) > cfg.fine_max_points:
            mine = np.sort(rng.choice(mine, cfg.fine_max_points, replace=False))
        if len(mine) >= cfg.min_inliers:
            gate = 0.010 if type(m) in (CylinderModel, SquarePillarModel) else cfg.mesh_fine_gate_m
            T = refine(mf, scene.full_points[mine], scene.full_origins[mine], T, cfg.fine_iterations,
                       gate, cfg.inlier_dist_m, free_roll=m.symmetry.continuous_z).T
        out.append(Candidate(c.model_id, T, c.explained, c.support, c.see_through, c.score))
    return out


def _owners(chosen: list[Candidate], models: dict, clouds: dict, P: np.ndarray,
            rng: np.random.Generator) -> np.ndarray:
    """For each point, the index of the selected object whose surface is nearest, or -1 (none near)."""
    dist = np.full((len(chosen), len(P)), np.inf)
    for k, c in enumerate(chosen):
        near = local_indices(P, c.T[:3, 3], models[c.model_id].bounding_radius_m + 0.01, len(P), rng)
        _, dist[k, near] = clouds[c.model_id][1].index.nearest((P[near] - c.T[:3, 3]) @ c.T[:3, :3])
    owner = dist.argmin(axis=0) if len(chosen) else np.zeros(len(P), np.int64)
    return np.where(np.isfinite(dist.min(axis=0, initial=np.inf)), owner, -1)
