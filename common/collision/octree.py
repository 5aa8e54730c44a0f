"""The measured point cloud as a coal octree at a configurable resolution.

Octree leaves inflate obstacles by up to one voxel (no missed collisions): about 3 mm for the hand at the
default 5 mm resolution (FIELD-NOTES).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.errors import GeometryError

__all__ = ["DEFAULT_RESOLUTION_M", "CloudOctree", "build_octree", "validate_cloud"]

DEFAULT_RESOLUTION_M = 0.005


class CloudOctree(NamedTuple):
    """A coal ``OcTree`` of a cloud: ``tree``, its ``resolution_m`` [m] and the ``n_points`` it holds."""

    tree: object
    resolution_m: float
    n_points: int


def validate_cloud(points: np.ndarray, name: str = "cloud") -> np.ndarray:
    """``points`` as float64 (N, 3), or raise ``GeometryError`` naming the bad shape or the first NaN."""
    p = np.asarray(points, dtype=float)
    if p.size == 0:
        return p.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise GeometryError(f"{name} must be (N, 3) points [m], got shape {p.shape}")
    if not np.isfinite(p).all():  # one pass; the row only when something is wrong
        i = int(np.flatnonzero(~np.isfinite(p).all(axis=1))[0])
        raise GeometryError(f"{name}[{i}] is not finite: {p[i].tolist()}")
    return p


def build_octree(points: np.ndarray, resolution_m: float = DEFAULT_RESOLUTION_M) -> CloudOctree:
    """Build the octree of ``points`` (N, 3) [m] in the robot base frame."""
    import coal

    if not (np.isfinite(resolution_m) and resolution_m > 0):
        raise GeometryError(f"octree resolution_m must be > 0 [m], got {resolution_m!r}")
    p = validate_cloud(points)
    if len(p) == 0:
        p = np.array([[0.0, 0.0, -1e3]])  # coal needs one point; far below the table
    return CloudOctree(coal.makeOctree(np.ascontiguousarray(p), float(resolution_m)), float(resolution_m),
                       len(points))
