"""Convex decomposition of a part's mesh with CoACD (approximate convex decomposition that keeps concave
features: an L-angle becomes its two legs, a pipe its wall in segments, where a convex hull would be a solid
block). The pieces are what collision checking, the path planner's held part and MuJoCo use as the part's
shape (``ObjectModel.convex_pieces``)."""

from __future__ import annotations

import numpy as np

from common.parts.model import ConvexPiece

__all__ = ["DEFAULT_CONCAVITY", "decompose"]

DEFAULT_CONCAVITY = 0.03
"""CoACD's concavity threshold (its ``threshold``: the largest concavity left in a piece, relative to the
mesh's size; CoACD's own default 0.05 left the inside of a 34 mm T-pipe's bore 1-2 mm under a piece)."""


def decompose(vertices: np.ndarray, faces: np.ndarray, concavity: float = DEFAULT_CONCAVITY,
              max_pieces: int = 32, seed: int = 0) -> list[ConvexPiece]:
    """The convex pieces of a watertight mesh (vertices (V, 3) [m], faces (F, 3)), deterministic given
    ``seed``; at most ``max_pieces`` (CoACD merges the closest beyond that)."""
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)),
                            threshold=concavity, max_convex_hull=max_pieces, seed=seed)
    return [ConvexPiece.from_hull(np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)) for v, f in parts]
