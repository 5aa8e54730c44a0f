"""The hand's interference model against the cloud (Fig. 9), fast enough for ~1,000 poses per request.

The cloud left to these checks is what no fitted object or bin wall explains (those are checked exactly);
when it is small (a few hundred points) every pose is tested against every point at once, exactly, with
counts. Otherwise, deciding collides / free: the hand's boxes against a coal octree of the non-target points, one
``coal.collide`` per part, fingers first, stopping at the first part that hits (a colliding pose rarely
needs more than one call). Octree leaves inflate the cloud by up to one voxel, so the answer is
conservative: a pose called free is free; one called colliding may be up to a voxel clear.
Counting: the exact points inside each part (``common.collision.hand_check.count_hand_points``) for the
rejection records, a bounded number per request since it costs ~0.1-0.2 ms a pose; a pose whose exact count
is below the threshold is re-admitted. Exact counting for every pose costs 100-200 ms per request
(measured), the octree decision 15-20 ms for ~800 poses. Lengths [m].
"""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np

from common.collision.hand_check import HandModel, count_hand_points
from common.collision.hand_cloud import remove_sparse
from common.collision.octree import CloudOctree, build_octree
from common.parts import CylinderModel, ObjectModel, SquarePillarModel
from common.se3 import inv, transform_points

__all__ = ["CloudChecker", "OctreeHits", "all_pairs_counts", "crop", "remove_sparse", "target_distance",
           "voxel_octree"]


def crop(cloud: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The points of ``cloud`` (N, 3) inside the box [``lo``, ``hi``] [m], as float64 (column-wise tests:
    several times faster than a row-wise ``all(axis=1)`` on large clouds)."""
    c = np.asarray(cloud)
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    m = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
    return c[m].astype(float)


def target_distance(points: np.ndarray, model: ObjectModel, T_base_object: np.ndarray,
                    margin_m: float) -> np.ndarray:
    """Signed distances (N,) [m] of ``points`` (N, 3) to the fitted target as
    ``common.collision.hand_check.target_points`` computes them, for the points that can lie within
    ``margin_m`` of it; +inf for the others (beyond its bounding sphere by more than the margin: only for
    the models whose signed distance is exact, a cylinder or a square pillar; else all are computed)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.full(len(p), np.inf)
    T = np.asarray(T_base_object, dtype=float)
    if isinstance(model, CylinderModel | SquarePillarModel):
        reach = model.bounding_radius_m + margin_m + 1e-6
        rel = p - T[:3, 3]
        idx = np.flatnonzero((rel[:, 0] ** 2 + rel[:, 1] ** 2) + rel[:, 2] ** 2 <= reach * reach)
    else:
        idx = np.arange(len(p))
    if len(idx):
        out[idx] = model.signed_distance(transform_points(inv(T), p[idx]))
    return out


def voxel_octree(points: np.ndarray, resolution_m: float) -> CloudOctree:
    """The coal octree of ``points`` [m], built from one point per occupied voxel (its centre, on the
    octree's own grid, so the same leaves are occupied): faster when voxels hold many points (the build
    costs ~0.5 us a point), e.g. a 10 mm octree of a 2 mm-spaced cloud."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return build_octree(p, resolution_m)
    ijk = np.floor(p / resolution_m).astype(np.int64)
    lo = ijk.min(axis=0)
    ijk -= lo
    dims = ijk.max(axis=0) + 1
    key = np.unique((ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2])
    cells = np.column_stack([key // (dims[1] * dims[2]), (key // dims[2]) % dims[1], key % dims[2]]) + lo
    return build_octree((cells + 0.5) * resolution_m, resolution_m)


class OctreeHits(NamedTuple):
    """Per pose: ``bad`` (P,) and ``part`` (P,) the first part found colliding (-1 where free); ``counts``
    (P, K) the exact points per part when the checker is exact (else None)."""

    bad: np.ndarray
    part: np.ndarray
    counts: np.ndarray | None = None


def all_pairs_counts(T: np.ndarray, points: np.ndarray, hand: HandModel, chunk: int = 256) -> np.ndarray:
    """Exact points (P, K) inside each part at poses ``T`` (P, 4, 4), every pose against every point at
    once (for small clouds), the region between the fingers left out."""
    P, K = len(T), len(hand.names)
    counts = np.zeros((P, K), dtype=np.int64)
    if P == 0 or len(points) == 0:
        return counts
    # the parts' union box, grown a hair: the pairs outside it are in no part (the exact tests on the rest)
    lo = (hand.centres - hand.halves).min(axis=0) - 1e-9
    hi = (hand.centres + hand.halves).max(axis=0) + 1e-9
    for a in range(0, P, chunk):
        Tc = T[a:a + chunk]
        L = np.einsum("pji,pnj->pni", Tc[:, :3, :3], points[None] - Tc[:, None, :3, 3])  # (p, N, 3)
        pi, ni = np.nonzero(((L >= lo) & (L <= hi)).all(axis=2))
        if len(pi) == 0:
            continue
        Ln = L[pi, ni]  # (t, 3)
        gap = (np.abs(Ln - hand.between_centre) <= hand.between_half).all(axis=1)
        for k in range(K):
            inside = (np.abs(Ln - hand.centres[k]) <= hand.halves[k]).all(axis=1) & ~gap
            counts[a:a + chunk, k] = np.bincount(pi[inside], minlength=len(Tc))
    return counts


class CloudChecker:
    """The points left to the cloud checks: exact all-pairs counts when they are few (a well-recognised
    scene leaves little unexplained), else an octree for decisions and exact counts on request."""

    def __init__(self, points: np.ndarray, resolution_m: float, max_all_pairs: int = 400):
        self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        self.exact = len(self.points) <= max_all_pairs
        self.octree: CloudOctree | None = None
        if len(self.points) and not self.exact:
            self.octree = build_octree(self.points, resolution_m)
        self._req = coal.CollisionRequest()
        self._eye = coal.Transform3s()

    def hits(self, T: np.ndarray, hand: HandModel) -> OctreeHits:
        """Which of the poses ``T`` (P, 4, 4) put a part of ``hand`` into the octree."""
        P = len(T)
        bad = np.zeros(P, dtype=bool)
        part = np.full(P, -1)
        if self.exact:
            counts = all_pairs_counts(T, self.points, hand)
            total = counts.sum(axis=1)
            return OctreeHits(total > 0, np.where(total > 0, counts.argmax(axis=1), -1), counts)
        if self.octree is None or P == 0:
            return OctreeHits(bad, part)
        names = hand.names
        order = [k for k, n in enumerate(names) if n.startswith("finger")] + [
            k for k, n in enumerate(names) if not n.startswith("finger")]
        boxes = [coal.Box(*(2 * hand.halves[k])) for k in range(len(names))]
        tree, req, eye = self.octree.tree, self._req, self._eye
        centres = np.einsum("pij,kj->pki", T[:, :3, :3], hand.centres) + T[:, None, :3, 3]  # (P, K, 3)
        for i in range(P):
            R = T[i, :3, :3]
            for k in order:
                if coal.collide(boxes[k], coal.Transform3s(R, centres[i, k]), tree, eye, req,
                                coal.CollisionResult()):
                    bad[i], part[i] = True, k
                    break
        return OctreeHits(bad, part)

    def exact_counts(self, T: np.ndarray, hand: HandModel) -> np.ndarray:
        """Exact points (P, K) inside each part at poses ``T``, the region between the fingers left out."""
        if len(T) == 0 or len(self.points) == 0:
            return np.zeros((len(T), len(hand.names)), dtype=np.int64)
        if self.exact:
            return all_pairs_counts(T, self.points, hand)
        return count_hand_points(T, self.points, hand).counts
