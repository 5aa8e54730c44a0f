"""Nearest-neighbour queries on (N, 3) float64 point sets, through Open3D's tensor NNS (scipy is not a dependency)."""

from __future__ import annotations

import numpy as np
import open3d.core as o3c

__all__ = ["GridIndex", "Index", "local_indices", "row_norms"]


def row_norms(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=1)`` of an (N, 3) array, by einsum: a third of the cost on the small arrays
    of the inner loops, where norm's axis handling dominates."""
    return np.sqrt(np.einsum("ij,ij->i", v, v))


class Index:
    """k-nearest and radius queries over fixed points [m]. An empty set answers every query with index -1.
    The search structures are built on the first query that needs them (an index never asked costs
    nothing)."""

    def __init__(self, points: np.ndarray):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        self._nns = None
        self._knn_built = False
        self._radius: float | None = None

    def _search(self):
        if self._nns is None and len(self.points):
            self._nns = o3c.nns.NearestNeighborSearch(o3c.Tensor(self.points))
        return self._nns

    def __len__(self) -> int:
        return len(self.points)

    def knn(self, queries: np.ndarray, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Indices (Q, k) and distances (Q, k) [m] of the k nearest points; k is capped by the set size."""
        q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        k = max(1, min(k, len(self.points)))
        if not len(self.points) or len(q) == 0:
            return np.full((len(q), k), -1, np.int64), np.full((len(q), k), np.inf)
        nns = self._search()
        if not self._knn_built:
            nns.knn_index()
            self._knn_built = True
        idx, d2 = nns.knn_search(o3c.Tensor(q), k)
        return idx.numpy().astype(np.int64), np.sqrt(d2.numpy())

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index (Q,) and distance (Q,) [m] of the nearest point."""
        idx, d = self.knn(queries, 1)
        return idx[:, 0], d[:, 0]

    def radius(self, queries: np.ndarray, radius_m: float, max_nn: int) -> tuple[np.ndarray, np.ndarray]:
        """Up to ``max_nn`` neighbours within ``radius_m`` [m]: indices (Q, max_nn), -1 padded, and distances."""
        q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        if not len(self.points) or len(q) == 0:
            return np.full((len(q), max_nn), -1, np.int64), np.full((len(q), max_nn), np.inf)
        if self._radius != radius_m:
            self._search().hybrid_index(radius_m)
            self._radius = radius_m
        idx, d2, _ = self._nns.hybrid_search(o3c.Tensor(q), radius_m, max_nn)
        idx = idx.numpy().astype(np.int64)
        d = np.where(idx >= 0, np.sqrt(d2.numpy()), np.inf)
        return idx, d


class GridIndex:
    """Approximate k-nearest queries into a fixed, small point set (an object model) by lookup: every cell
    of a grid of ``cell_m`` [m] covering the points' box grown by ``margin_m`` holds the k nearest points of
    its centre. A query returns those k candidates with exact distances; queries outside the grid get -1 and
    inf. Exact when the true nearest is among the centre's k nearest (cells smaller than the sampling)."""

    def __init__(self, points: np.ndarray, cell_m: float, margin_m: float, k: int = 4):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        self.cell = float(cell_m)
        self.lo = self.points.min(axis=0) - margin_m
        self.dims = np.ceil((self.points.max(axis=0) + margin_m - self.lo) / self.cell).astype(np.int64) + 1
        g = np.stack(np.meshgrid(*[np.arange(n) for n in self.dims], indexing="ij"), axis=-1).reshape(-1, 3)
        idx, _ = Index(self.points).knn(self.lo + (g + 0.5) * self.cell, k)
        self.k = idx.shape[1]
        # one more row, of -1, for every query outside the grid (a lookup without a boolean gather)
        self.table = np.vstack([idx, np.full((1, self.k), -1)]).astype(np.int32)
        self._outside = len(idx)
        self._strides = np.array([self.dims[1] * self.dims[2], self.dims[2], 1], np.int64)
        self._dims_u = self.dims.astype(np.uint64)
        self._points_t = np.ascontiguousarray(self.points.T)  # (3, N): gathered a coordinate at a time

    def knn(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate indices (Q, k) and their exact distances (Q, k) [m].

        Written for speed (this lookup is a third of recognition's time): the inside test on the cells as
        unsigned integers (a negative cell wraps to a huge one) and the candidates gathered a coordinate at
        a time from the transposed points; ``np.all(..., axis=1)`` and a (Q, k, 3) row gather cost 3x as
        much here, recognition's median per scene +11 % (measured on the 48 check scenes)."""
        q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        cell = np.floor((q - self.lo) / self.cell).astype(np.int64)
        in_range = cell.view(np.uint64) < self._dims_u
        inside = in_range[:, 0] & in_range[:, 1] & in_range[:, 2]
        idx = self.table.take(np.where(inside, cell @ self._strides, self._outside), axis=0)
        diff = self._points_t.take(idx, axis=1) - q.T[:, :, None]  # (3, Q, k); outside rows: overwritten
        d = np.sqrt(np.einsum("jqk,jqk->qk", diff, diff))
        d[~inside] = np.inf
        return idx, d

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index (Q,) and distance (Q,) [m] of the nearest candidate."""
        idx, d = self.knn(queries)
        rows, best = np.arange(len(d)), d.argmin(axis=1)
        return idx[rows, best], d[rows, best]


def local_indices(points: np.ndarray, c: np.ndarray, r: float, cap: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of points within ``r`` [m] of ``c``, at most ``cap`` of them (a seeded random subset)."""
    idx = np.flatnonzero(np.abs(points[:, 0] - c[0]) <= r)  # a necessary condition first: a cheap test
    q = points[idx] - c
    idx = idx[np.einsum("ij,ij->i", q, q) < r * r]
    if len(idx) > cap:
        idx = np.sort(rng.choice(idx, cap, replace=False))
    return idx
