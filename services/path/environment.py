"""The static collision world of a request as coal geometry with bounding boxes for the broad phase: the
cloud octree (with the boxes of its occupied grid cells) and exact primitives (fitted objects, walls)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.collision.octree import CloudOctree
from common.collision.primitives import Obstacle, coal_geometry

__all__ = ["EnvItem", "cloud_item", "obstacle_items"]


class EnvItem(NamedTuple):
    """A static obstacle: ``kind`` "cloud" or "obstacle", a coal ``geom`` at ``tf``, AABB ``lo``/``hi`` [m];
    a cloud also has the tight AABBs of its occupied grid cells (``cells_lo``/``cells_hi`` (C, 3)), so a
    part near the cloud's overall box but far from every point costs no octree call."""

    name: str
    kind: str
    geom: object
    tf: object
    lo: np.ndarray
    hi: np.ndarray
    cells_lo: np.ndarray | None = None
    cells_hi: np.ndarray | None = None


def _tf(T: np.ndarray):
    import coal

    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def obstacle_items(obstacles: list[Obstacle]) -> list[EnvItem]:
    """Exact primitives (fitted objects, walls) with their world AABBs."""
    items = []
    for ob in obstacles:
        T = np.asarray(ob.T_base_obstacle, dtype=float)
        if ob.kind == "box":
            ext = np.abs(T[:3, :3]) @ np.asarray(ob.size, dtype=float)
        else:  # cylinder / capsule along local z
            r, h = ob.size[0], ob.size[1] + (ob.size[0] if ob.kind == "capsule" else 0.0)
            z = np.abs(T[:3, 2])
            ext = z * h + r * np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
        items.append(EnvItem(ob.name, "obstacle", coal_geometry(ob.kind, ob.size), _tf(T),
                             T[:3, 3] - ext, T[:3, 3] + ext))
    return items


def cloud_item(octree: CloudOctree, points: np.ndarray, cell_m: float = 0.08) -> EnvItem | None:
    """The cloud octree (None when the cloud is empty): its AABB and its occupied ``cell_m`` [m] grid cells'
    point AABBs, all grown by one voxel."""
    if len(points) == 0:
        return None
    r = octree.resolution_m
    cell = np.floor(points / cell_m).astype(np.int64)
    cell -= cell.min(axis=0)
    key = (cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]) * (cell[:, 2].max() + 1) + cell[:, 2]
    order = np.argsort(key, kind="stable")
    k, p = key[order], points[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])  # one group per occupied cell
    lo, hi = np.minimum.reduceat(p, starts, axis=0), np.maximum.reduceat(p, starts, axis=0)
    return EnvItem("cloud", "cloud", octree.tree, _tf(np.eye(4)), points.min(axis=0) - r, points.max(axis=0) + r,
                   lo - r, hi + r)
