"""The static collision world of a request as coal geometry with bounding boxes for the broad phase: the
cloud octree (with the boxes of its occupied grid cells; built on first use) and exact primitives (fitted
objects, walls)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.collision.octree import CloudOctree, build_octree
from common.collision.primitives import Obstacle, coal_geometry

__all__ = ["EnvItem", "LazyOctree", "cloud_item", "geometry", "obstacle_items"]


class LazyOctree:
    """The coal octree of ``points`` (N, 3) [m] at ``resolution_m`` [m], built on first use of ``tree``: a
    request whose robot never comes near a cloud (the broad phase clears every configuration) needs only
    the cloud's cell boxes, not its octree."""

    def __init__(self, points: np.ndarray, resolution_m: float):
        self.points, self.resolution_m = points, float(resolution_m)
        self._tree = None

    @property
    def tree(self):
        if self._tree is None:
            self._tree = build_octree(self.points, self.resolution_m).tree
        return self._tree


def geometry(item: EnvItem):
    """The coal geometry of ``item`` (a lazy octree built now if it was not yet)."""
    g = item.geom
    return g.tree if isinstance(g, LazyOctree) else g


class EnvItem(NamedTuple):
    """A static obstacle: ``kind`` "cloud" or "obstacle", a coal ``geom`` at ``tf`` (a cloud's may be a
    ``LazyOctree``: use ``geometry(item)``), AABB ``lo``/``hi`` [m];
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
    """Exact primitives (fitted objects, walls) with their world AABBs (cached by value: the bin and drop-off
    walls repeat from request to request; the items are never modified)."""
    return [_obstacle_item(ob.name, ob.kind, tuple(ob.size), np.asarray(ob.T_base_obstacle, dtype=float), ob.piece)
            for ob in obstacles]


_ITEMS: dict[tuple, tuple[object, EnvItem]] = {}


def _obstacle_item(name: str, kind: str, size: tuple, T: np.ndarray, piece=None) -> EnvItem:
    key = (name, kind, size, T.tobytes(), id(piece))
    got = _ITEMS.get(key)
    if got is not None and got[0] is piece:  # a convex piece by identity (the entry keeps it alive)
        return got[1]
    if kind == "convex":  # the exact box of its vertices
        v = piece.vertices @ T[:3, :3].T
        lo, hi = T[:3, 3] + v.min(axis=0), T[:3, 3] + v.max(axis=0)
    else:
        if kind == "box":
            ext = np.abs(T[:3, :3]) @ np.asarray(size, dtype=float)
        else:  # cylinder / capsule along local z
            r, h = size[0], size[1] + (size[0] if kind == "capsule" else 0.0)
            z = np.abs(T[:3, 2])
            ext = z * h + r * np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
        lo, hi = T[:3, 3] - ext, T[:3, 3] + ext
    item = EnvItem(name, "obstacle", coal_geometry(kind, size, piece), _tf(T), lo, hi)
    if len(_ITEMS) >= 1024:  # bounded: fitted objects make new keys (a mesh part one a piece)
        _ITEMS.clear()
    _ITEMS[key] = (piece, item)
    return item


def cloud_item(octree: CloudOctree | LazyOctree, points: np.ndarray, cell_m: float = 0.08) -> EnvItem | None:
    """The cloud octree (None when the cloud is empty): its AABB and its occupied ``cell_m`` [m] grid cells'
    point AABBs, all grown by one voxel. A ``LazyOctree`` stays unbuilt until a narrow-phase test needs it."""
    if len(points) == 0:
        return None
    r = octree.resolution_m
    cell = np.floor(points / cell_m).astype(np.int64)
    cell -= cell.min(axis=0)
    key = (cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]) * (cell[:, 2].max() + 1) + cell[:, 2]
    order = np.argsort(key)  # any order within a cell: its min and max are the same
    k, p = key[order], points[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])  # one group per occupied cell
    lo, hi = np.minimum.reduceat(p, starts, axis=0), np.maximum.reduceat(p, starts, axis=0)
    geom = octree if isinstance(octree, LazyOctree) else octree.tree
    return EnvItem("cloud", "cloud", geom, _tf(np.eye(4)), lo.min(axis=0) - r, hi.max(axis=0) + r, lo - r, hi + r)
