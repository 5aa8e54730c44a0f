"""Nearest-neighbour queries on (N, 3) float64 point sets, through Open3D's tensor NNS (scipy is not a dependency)."""

from __future__ import annotations

import numpy as np
import open3d.core as o3c

__all__ = ["Index"]


class Index:
    """k-nearest and radius queries over fixed points [m]. An empty set answers every query with index -1."""

    def __init__(self, points: np.ndarray):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        self._nns = None
        self._radius: float | None = None
        if len(self.points):
            self._nns = o3c.nns.NearestNeighborSearch(o3c.Tensor(self.points))
            self._nns.knn_index()

    def __len__(self) -> int:
        return len(self.points)

    def knn(self, queries: np.ndarray, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Indices (Q, k) and distances (Q, k) [m] of the k nearest points; k is capped by the set size."""
        q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        k = max(1, min(k, len(self.points)))
        if self._nns is None or len(q) == 0:
            return np.full((len(q), k), -1, np.int64), np.full((len(q), k), np.inf)
        idx, d2 = self._nns.knn_search(o3c.Tensor(q), k)
        return idx.numpy().astype(np.int64), np.sqrt(d2.numpy())

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index (Q,) and distance (Q,) [m] of the nearest point."""
        idx, d = self.knn(queries, 1)
        return idx[:, 0], d[:, 0]

    def radius(self, queries: np.ndarray, radius_m: float, max_nn: int) -> tuple[np.ndarray, np.ndarray]:
        """Up to ``max_nn`` neighbours within ``radius_m`` [m]: indices (Q, max_nn), -1 padded, and distances."""
        q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        if self._nns is None or len(q) == 0:
            return np.full((len(q), max_nn), -1, np.int64), np.full((len(q), max_nn), np.inf)
        if self._radius != radius_m:
            self._nns.hybrid_index(radius_m)
            self._radius = radius_m
        idx, d2, _ = self._nns.hybrid_search(o3c.Tensor(q), radius_m, max_nn)
        idx = idx.numpy().astype(np.int64)
        d = np.where(idx >= 0, np.sqrt(d2.numpy()), np.inf)
        return idx, d
