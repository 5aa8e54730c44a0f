"""One policy for "the hand along a straight approach vs the cloud and the fitted objects", shared by the
grasp planner (which picks the grasps) and the path planner (which must then accept their approach).

The points the hand is checked against (``hand_points``) are the measured cloud minus
- the table band (below the table top plus ``table_band_m``: the table is checked as a plane),
- the target's own points (within ``target_margin_m`` of its fitted model: the target belongs between
  the fingers and is checked exactly against the other parts),
- the points explained by another fitted object or a bin wall (within ``explained_margin_m`` of the
  primitive's surface: those are checked exactly against the primitive instead),
- isolated points (fewer than ``sparse_min_points`` in the 3 x 3 x 3 voxels of ``sparse_voxel_m`` around
  them, on a grid fixed in the base frame so a crop of the cloud gives the same answer near the hand).

The hand (``hand_at``, parts grown by ``cloud_margin_m``) interferes with a point inside a part, the region
between the fingers left out. Its straight approach along its own Z_E sweeps exactly the parts stretched
back by the approach length (``swept_hand``), so the swept check is exact, with no sampling. Lengths [m].
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.collision.convex import distance, distance_bound
from common.collision.hand_check import HandModel, count_hand_points, hand_model, target_points
from common.parts import ConvexPiece, ObjectModel

__all__ = ["HandCloudPolicy", "distance_to_primitive", "distances_to_primitives", "explained", "hand_at",
           "hand_point_indices", "hand_points", "remove_sparse", "swept_counts", "swept_hand"]


class HandCloudPolicy(BaseModel):
    """Which cloud points the hand is checked against, and the hand's margin against them. The grasp and
    path services take their defaults from here, so a grasp the one returns has an approach the other
    accepts."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    table_band_m: float = Field(0.012, ge=0, description="points below the table top plus this are the "
                                "table's [m]")
    target_margin_m: float = Field(0.006, ge=0, description="points this close to the target's fitted model "
                                   "are its own [m] (recognition error + noise)")
    explained_margin_m: float = Field(0.006, ge=0, description="points this close to another fitted object "
                                      "or a bin wall (its surface, not grown) are left to its exact check [m]")
    sparse_voxel_m: float = Field(0.008, gt=0, description="isolated-point filter: voxel [m]")
    sparse_min_points: int = Field(4, ge=1, description="fewer points in the 3 x 3 x 3 neighbourhood: an "
                                   "outlier, dropped (1: keep all)")
    cloud_margin_m: float = Field(0.002, ge=0, description="hand parts grown by this against the points [m]")
    include_lrf: bool = Field(True, description="the wrist LRF housing is part of the hand")


@lru_cache(maxsize=64)
def hand_at(opening_m: float, include_lrf: bool, margin_m: float) -> HandModel:
    """The hand (``common.collision.hand_check.hand_model``) at a finger gap, cached per opening [m]."""
    return hand_model(float(opening_m), include_lrf, float(margin_m))


def swept_hand(hand: HandModel, distance_m: float) -> HandModel:
    """The volume the hand's parts sweep moving ``distance_m`` [m] along +Z_E into ``hand``'s pose (the
    region between the fingers keeps its grasp-time size: a point that passes between the fingers on the
    way lies in the palm's swept box)."""
    if distance_m <= 0:
        return hand
    centres = hand.centres.copy()
    halves = hand.halves.copy()
    centres[:, 2] -= distance_m / 2
    halves[:, 2] += distance_m / 2
    return hand._replace(centres=centres, halves=halves)


def remove_sparse(points: np.ndarray, voxel_m: float, min_points: int) -> np.ndarray:
    """Mask (N,) of the points kept: those with at least ``min_points`` points (themselves included) in
    the 3 x 3 x 3 voxels of ``voxel_m`` [m] around their own, on a grid aligned with the base frame's
    origin. Drops isolated outliers (range-finder mixed pixels), which the hand would otherwise hit."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0 or min_points <= 1:
        return np.ones(len(p), dtype=bool)
    ijk = np.floor(p / voxel_m).astype(np.int64)
    ijk -= ijk.min(axis=0) - 1
    dims = ijk.max(axis=0) + 2
    if np.prod(dims) <= 4_000_000:  # a dense grid: counts, then the 27-cell box sums
        grid = np.bincount((ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2],
                           minlength=int(np.prod(dims))).reshape(dims)
        g = grid.astype(np.int32)  # separable 3 x 3 x 3 box sum, over the interior cells
        g = g[:-2] + g[1:-1] + g[2:]
        g = g[:, :-2] + g[:, 1:-1] + g[:, 2:]
        g = g[:, :, :-2] + g[:, :, 1:-1] + g[:, :, 2:]
        return g[ijk[:, 0] - 1, ijk[:, 1] - 1, ijk[:, 2] - 1] >= min_points
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]  # sparse: sorted cells, looked up
    cells, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    total = np.zeros(len(cells), dtype=np.int64)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                nb = cells + (dx * dims[1] + dy) * dims[2] + dz
                pos = np.minimum(np.searchsorted(cells, nb), len(cells) - 1)
                total += np.where(cells[pos] == nb, counts[pos], 0)
    return total[inverse.ravel()] >= min_points


def distance_to_primitive(kind: str, size: tuple[float, ...], T_base: np.ndarray, p: np.ndarray,
                          piece: ConvexPiece | None = None) -> np.ndarray:
    """Distance (N,) [m] of points ``p`` (N, 3) in base from a primitive (0 inside): ``box`` (half extents),
    ``cylinder`` / ``capsule`` (radius, half length) along its local z, centred at ``T_base``; ``convex``:
    ``piece`` (exact: ``common.collision.convex.distance``)."""
    local = (p - T_base[:3, 3]) @ T_base[:3, :3]
    if kind == "convex":
        return distance(piece, local)
    if kind == "box":
        return np.linalg.norm(np.maximum(np.abs(local) - np.asarray(size), 0.0), axis=1)
    radial = np.hypot(local[:, 0], local[:, 1])
    axial = np.abs(local[:, 2]) - size[1]
    if kind == "capsule":
        return np.maximum(np.hypot(radial, np.maximum(axial, 0.0)) - size[0], 0.0)
    return np.hypot(np.maximum(radial - size[0], 0.0), np.maximum(axial, 0.0))


def distances_to_primitives(kinds, sizes, T_base: np.ndarray, p: np.ndarray, pieces=None,
                            reach_m: float = np.inf) -> np.ndarray:
    """Distance (M, N) [m] of points ``p`` (N, 3) from each of M primitives (``distance_to_primitive``), one
    broadcast per kind. A "convex" one (``pieces[i]``) gets a lower bound, not its distance: the distance to
    the sphere round its box, to its box for the points within ``reach_m`` of the sphere, and for those
    within ``reach_m`` of the box the larger of that and its planes' bound (``convex.distance_bound``): the
    piece lies inside all three. A caller that drops what lies farther than it can reach drops nothing it
    could touch; a caller that must know a point is within a distance may trust only 0 (inside)."""
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    out = np.empty((len(kinds), len(p)))
    for kind in set(kinds):
        m = np.array([i for i, k in enumerate(kinds) if k == kind])
        T = T_base[m]
        if kind == "convex":
            # the spheres first, in one product (|p|^2 - 2 p.c + |c|^2): most points are far from most pieces
            c = T[:, :3, 3]
            d2 = (p * p).sum(axis=1)[None] - 2.0 * (c @ p.T) + (c * c).sum(axis=1)[:, None]
            rb = np.linalg.norm(np.array([sizes[i] for i in m], dtype=float), axis=1)
            sphere = np.maximum(np.sqrt(np.maximum(d2, 0.0)) - rb[:, None] - 1e-9, 0.0)  # (rounding: stay below)
            out[m] = sphere
            for j, i in enumerate(m):
                close = np.flatnonzero(sphere[j] <= reach_m)
                if len(close):
                    local = (p[close] - T_base[i, :3, 3]) @ T_base[i, :3, :3]
                    box = np.linalg.norm(np.maximum(np.abs(local) - np.asarray(sizes[i]), 0.0), axis=1)
                    near = np.flatnonzero(box <= reach_m)
                    box[near] = np.maximum(box[near], distance_bound(pieces[i], local[near]))
                    out[i, close] = box
            continue
        local = np.matmul(p[None] - T[:, None, :3, 3], T[:, :3, :3])  # (m, N, 3)
        sz = np.array([sizes[i] for i in m], dtype=float)
        if kind == "box":
            out[m] = np.linalg.norm(np.maximum(np.abs(local) - sz[:, None, :], 0.0), axis=2)
            continue
        radial = np.hypot(local[..., 0], local[..., 1])
        axial = np.abs(local[..., 2]) - sz[:, 1:2]
        if kind == "capsule":
            out[m] = np.maximum(np.hypot(radial, np.maximum(axial, 0.0)) - sz[:, 0:1], 0.0)
        else:
            out[m] = np.hypot(np.maximum(radial - sz[:, 0:1], 0.0), np.maximum(axial, 0.0))
    return out


def explained(points: np.ndarray, kinds, sizes, T_base: np.ndarray, margin_m: float, pieces=None) -> np.ndarray:
    """Mask (N,) of the points within ``margin_m`` [m] of one of the primitives (``kinds`` (M,), ``sizes``
    (M,), ``T_base`` (M, 4, 4); ``pieces`` (M,): the convex ones' pieces, None elsewhere); only the points near
    each primitive's bounding box are evaluated. Exact for every kind (a convex piece's distance is exact
    here, ``convex.distance``): a point left out of the cloud checks is one the exact check covers."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.zeros(len(p), dtype=bool)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    pieces = pieces if pieces is not None else (None,) * len(kinds)
    for kind, size, T, piece in zip(kinds, sizes, T_base, pieces, strict=True):
        half = np.asarray(size if kind in ("box", "convex") else (size[0], size[0], size[1] + (
            size[0] if kind == "capsule" else 0.0)), dtype=float)
        c, lim = T[:3, 3], np.abs(T[:3, :3]) @ half + margin_m  # the primitive's axis-aligned box in base
        idx = np.flatnonzero((np.abs(x - c[0]) <= lim[0]) & (np.abs(y - c[1]) <= lim[1])
                             & (np.abs(z - c[2]) <= lim[2]))
        idx = idx[~out[idx]]
        if len(idx):
            out[idx[distance_to_primitive(kind, size, T, p[idx], piece) <= margin_m]] = True
    return out


def hand_points(cloud: np.ndarray, target: tuple[ObjectModel, np.ndarray] | None, kinds, sizes,
                T_base: np.ndarray, table_z_m: float, policy: HandCloudPolicy, pieces=None) -> np.ndarray:
    """The points (M, 3) [m, float64] of ``cloud`` the hand is checked against (see the module doc):
    ``target`` (model, T_base_object) or None; the other fitted objects and the bin walls as primitives
    (``kinds``, ``sizes``, ``T_base``, the convex ones' ``pieces``), not grown."""
    p = np.asarray(cloud, dtype=float).reshape(-1, 3)
    return p[hand_point_indices(p, target, kinds, sizes, T_base, table_z_m, policy, pieces=pieces)]


def hand_point_indices(cloud: np.ndarray, target: tuple[ObjectModel, np.ndarray] | None, kinds, sizes,
                       T_base: np.ndarray, table_z_m: float, policy: HandCloudPolicy,
                       target_distance: np.ndarray | None = None, pieces=None) -> np.ndarray:
    """The indices (M,) into ``cloud`` of ``hand_points``; ``target_distance`` (N,): the cloud's signed
    distances [m] to the target's model if already known (else computed here); ``pieces``: the convex
    primitives' pieces (None: no convex ones)."""
    p = np.asarray(cloud, dtype=float).reshape(-1, 3)
    idx = np.flatnonzero(p[:, 2] >= table_z_m + policy.table_band_m)
    if len(idx) and target is not None:
        if target_distance is None:
            mine = target_points(p[idx], target[0], target[1], policy.target_margin_m)
        else:
            mine = np.asarray(target_distance)[idx] <= policy.target_margin_m
        idx = idx[~mine]
    if len(idx) and len(kinds):
        idx = idx[~explained(p[idx], kinds, sizes, np.asarray(T_base, dtype=float).reshape(-1, 4, 4),
                             policy.explained_margin_m, pieces)]
    return idx[remove_sparse(p[idx], policy.sparse_voxel_m, policy.sparse_min_points)]


def swept_counts(T_base_tcp: np.ndarray, points: np.ndarray, opening_m: float, approach_m: float,
                 policy: HandCloudPolicy) -> np.ndarray:
    """Exact points (P, K) inside each part of the hand at ``opening_m`` [m] swept along its straight
    approach of ``approach_m`` [m] (along Z_E) into the poses ``T_base_tcp`` (P, 4, 4)."""
    hand = swept_hand(hand_at(float(opening_m), policy.include_lrf, policy.cloud_margin_m), approach_m)
    T = np.asarray(T_base_tcp, dtype=float).reshape(-1, 4, 4)
    if len(points) == 0:
        return np.zeros((len(T), len(hand.names)), dtype=np.int64)
    return count_hand_points(T, points, hand).counts
