"""Scans of seeded random piles of catalogue parts as the cell sees them: poured into the bin and settled by
physics, scanned from the cell's four viewpoints by the sim's LRF (table points included, as a real sensor
sees them), each part's visible share measured against the truth. What ``binpick bench recognition
--models ...`` recognises, ours and the FPFH peer side by side; the same arrays as the shared scan-set format
(``sim.scanset``) plus ``truth_visible`` and the crop box the cell would send."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from common.messages.sim import ResetRequest, ScanRequest
from common.parts import Catalogue
from sim.scene import random_pile_scene

__all__ = ["VISIBLE_SHARE", "PileScan", "pile_scan", "visible_shares"]

VISIBLE_SHARE = 0.25
"""A part counts as visible (one recognition should find) when this share of its surface was scanned."""


@dataclass(frozen=True)
class PileScan:
    """One pile's scan and truth (base frame, metres)."""

    name: str
    points: np.ndarray  # (N, 3) float32
    origins: np.ndarray  # (N, 3) float32
    truth_T: np.ndarray  # noqa: N815 (K, 4, 4)
    truth_model: np.ndarray  # (K,) str
    truth_visible: np.ndarray  # (K,) share of each part's surface within 4 mm of a scanned point
    models: str  # JSON: model id -> spec (files absolute)
    crop_min_m: tuple[float, float, float]
    crop_max_m: tuple[float, float, float]


def visible_shares(points: np.ndarray, truth: list[tuple[object, np.ndarray]], dist_m: float = 0.004
                   ) -> np.ndarray:
    """For each (model, T_base_object): the share of its surface samples (4 mm) with a point within dist_m."""
    import open3d.core as o3c

    nns = o3c.nns.NearestNeighborSearch(o3c.Tensor(np.asarray(points, dtype=np.float64)))
    nns.knn_index()
    out = []
    for model, T in truth:
        p, _ = model.sample_surface(0.004, 0)
        q = np.asarray(p, dtype=float) @ T[:3, :3].T + T[:3, 3]
        _, d2 = nns.knn_search(o3c.Tensor(q), 1)
        out.append(float((np.sqrt(d2.numpy()[:, 0]) < dist_m).mean()))
    return np.array(out)


def pile_scan(catalogue: Catalogue, models: tuple[str, ...], n_objects: int, seed: int, core=None) -> PileScan:
    """Pour ``n_objects`` of ``models`` (an even share each) into the bin, settle, scan; ``core``: a
    ``sim.core.SimCore`` on ``catalogue`` to reuse."""
    from sim.core import SimCore

    core = core or SimCore(catalogue=catalogue)
    scene = random_pile_scene(n_objects, seed, models=tuple(models))
    reset = core.reset(ResetRequest(scene=scene))
    if not reset.ok:
        raise ValueError(f"pile '{scene.name}': the sim refused it: {reset.reason}")
    scan = core.scan(ScanRequest())
    truth = [(o.model_id, o.T_base_object.to_matrix()) for o in reset.objects]
    b = scene.bin
    margin = 0.03
    hx = b.inner_size_xy_m[0] / 2 + b.wall_thickness_m + margin
    hy = b.inner_size_xy_m[1] / 2 + b.wall_thickness_m + margin
    cx, cy = b.center_xy_m
    return PileScan(scene.name, scan.points, scan.origins, np.array([T for _, T in truth]),
                    np.array([m for m, _ in truth]),
                    visible_shares(scan.points, [(catalogue.get(m), T) for m, T in truth]),
                    json.dumps({m: catalogue.spec(m) for m in sorted(set(models))}),
                    (cx - hx, cy - hy, -0.03), (cx + hx, cy + hy, 0.45))
