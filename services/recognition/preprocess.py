"""Preprocessing (phase 1b): merge views, crop, downsample, remove outliers (isolated voxels) and
environment planes (table, bin walls: planes larger than any model, ``planes.py``), normals toward each
point's sensor.

All lengths in metres, base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from services.recognition.config import PreprocessConfig
from services.recognition.nn import Index, row_norms
from services.recognition.planes import environment_planes

__all__ = ["Scene", "estimate_normals", "merge_scans", "preprocess", "voxel_downsample"]


@dataclass(frozen=True)
class Scene:
    """A preprocessed cloud. ``full_*``: every kept measured point; ``points``/``normals``/``origins``: the
    voxel-downsampled search cloud, normals unit and facing each point's sensor origin; ``viewpoints``:
    distinct sensor origins (clustered at 5 cm)."""

    full_points: np.ndarray
    full_origins: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    origins: np.ndarray
    viewpoints: np.ndarray
    index: Index
    full_index: Index
    planes_removed: int
    environment: tuple = ()
    """Removed planes as (plane (4,) with its normal toward the sensors, footprint points (M, 3))."""
    env_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    env_origins: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """The search-cloud points removed with those planes, and their origins: free-space evidence still."""

    def penetrates_environment(self, surface: np.ndarray, depth_m: float, share: float = 0.05,
                               reach_m: float = 0.02) -> bool:
        """Would more than ``share`` of a solid's surface points [m] lie deeper than ``depth_m`` [m] behind a
        removed table or wall (within ``reach_m`` of its footprint)? Objects rest on the table; they do not
        sink into it (a corner pressed against a wall, with the fit's error, stays under the share)."""
        for plane, foot in self.environment:
            deep = surface[surface @ plane[:3] + plane[3] < -depth_m]
            if len(deep) > share * len(surface):
                _, d = Index(foot).nearest(deep - np.outer(deep @ plane[:3] + plane[3], plane[:3]))
                if (d < reach_m).sum() > share * len(surface):
                    return True
        return False

    def behind_environment(self, centre: np.ndarray, reach_m: float) -> bool:
        """Is ``centre`` [m] just behind a removed table or wall (on the side away from the sensors, by less
        than ``reach_m`` [m]) and within ``reach_m`` of its footprint? An object centred there would cut
        through a surface the sensor saw (things well behind a bin wall, seen over it, are fine)."""
        for plane, foot in self.environment:
            if -reach_m < centre @ plane[:3] + plane[3] < 0:
                foot_c = centre - (centre @ plane[:3] + plane[3]) * plane[:3]
                if np.min(row_norms(foot - foot_c)) < reach_m:
                    return True
        return False


def merge_scans(scans: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Stack (points, origins) pairs into one cloud (float64)."""
    if not scans:
        return np.zeros((0, 3)), np.zeros((0, 3))
    pts = np.vstack([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p, _ in scans])
    org = np.vstack([np.asarray(o, dtype=np.float64).reshape(-1, 3) for _, o in scans])
    return pts, org


def voxel_downsample(points: np.ndarray, origins: np.ndarray, voxel_m: float,
                     return_inverse: bool = False) -> tuple[np.ndarray, ...]:
    """Average points and their origins per voxel of ``voxel_m`` [m]; deterministic order. With
    ``return_inverse``, also each input point's voxel index."""
    keys = np.floor(points / voxel_m).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inv, counts = np.unique(flat, return_inverse=True, return_counts=True)
    n = len(counts)  # per-voxel sums in input order (as np.add.at would, much faster)
    out_p = np.column_stack([np.bincount(inv, points[:, i], n) for i in range(3)])
    out_o = np.column_stack([np.bincount(inv, origins[:, i], n) for i in range(3)])
    if return_inverse:
        return out_p / counts[:, None], out_o / counts[:, None], inv
    return out_p / counts[:, None], out_o / counts[:, None]


def estimate_normals(points: np.ndarray, origins: np.ndarray, radius_m: float, max_nn: int = 30) -> np.ndarray:
    """Unit normals by local PCA within ``radius_m`` [m] (at most ``max_nn`` neighbours), each turned to
    face its point's own sensor origin."""
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    n = np.asarray(pc.normals).copy()
    flip = np.einsum("ij,ij->i", n, origins - points) < 0
    n[flip] *= -1
    return n


def _viewpoints(origins: np.ndarray) -> np.ndarray:
    if len(origins) == 0:
        return np.zeros((0, 3))
    vp, _ = voxel_downsample(origins, origins, 0.05)
    return vp


def preprocess(points: np.ndarray, origins: np.ndarray, cfg: PreprocessConfig,
               model_extents: tuple[float, float], seed: int = 0) -> Scene:
    """Run the whole preprocessing chain. ``model_extents``: the two largest full extents of the largest model
    [m], which an environment plane must exceed."""
    pts, org = points, origins
    if cfg.crop_min_m is not None or cfg.crop_max_m is not None:
        lo = np.asarray(cfg.crop_min_m if cfg.crop_min_m is not None else [-np.inf] * 3)
        hi = np.asarray(cfg.crop_max_m if cfg.crop_max_m is not None else [np.inf] * 3)
        m = np.all((pts >= lo) & (pts <= hi), axis=1)
        pts, org = pts[m], org[m]
    if len(pts) == 0:
        z = np.zeros((0, 3))
        return Scene(z, z, z, z, z, z, Index(z), Index(z), 0)
    ds_p, ds_o, inv = voxel_downsample(pts, org, cfg.voxel_m, return_inverse=True)
    keep = np.ones(len(ds_p), bool)
    if cfg.outlier_min_neighbours > 0:  # isolated voxels: outliers
        # more than the minimum within the radius (the point itself counted): the (min + 1)-th nearest is
        # within it (a k-nearest query is cheaper than a radius query capped at that many); the radius scales
        # with the cloud's typical spacing (the median of those distances) when the scan is sparser
        _, d = Index(ds_p).knn(ds_p, cfg.outlier_min_neighbours + 1)
        if d.shape[1] > cfg.outlier_min_neighbours:
            radius = max(cfg.outlier_radius_m, cfg.outlier_spacing_factor * float(np.median(d[:, -1])))
            keep = d[:, -1] < radius
        else:
            keep = np.zeros(len(ds_p), bool)
    full_keep = keep[inv]
    ds_p, ds_o = ds_p[keep], ds_o[keep]
    nrm = estimate_normals(ds_p, ds_o, cfg.normal_radius_m) if len(ds_p) >= 3 else np.zeros_like(ds_p)
    env, backs = environment_planes(ds_p, nrm, cfg, model_extents, seed, _viewpoints(org).mean(axis=0))
    planes = [pl for pl, _ in env] + backs
    keep = np.ones(len(ds_p), bool)
    for pl in planes:
        keep &= np.abs(ds_p @ pl[:3] + pl[3]) >= cfg.plane_dist_m
        full_keep &= np.abs(pts @ pl[:3] + pl[3]) >= cfg.plane_dist_m
    pts, org = pts[full_keep], org[full_keep]
    env_p, env_o = ds_p[~keep], ds_o[~keep]
    ds_p, ds_o, nrm = ds_p[keep], ds_o[keep], nrm[keep]
    return Scene(full_points=pts, full_origins=org, points=ds_p, normals=nrm, origins=ds_o,
                 viewpoints=_viewpoints(org), index=Index(ds_p), full_index=Index(pts),
                 planes_removed=len(planes), environment=tuple(env), env_points=env_p, env_origins=env_o)
