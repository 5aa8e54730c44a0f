"""Pose hypotheses that assume no axis: point-pair-feature voting (Drost et al., "Model globally, match
locally", CVPR 2010), for parts of any shape (a user's CAD mesh).

A pair of oriented points (p1, n1), (p2, n2) has the feature F = (|d|, angle(n1, d), angle(n2, d),
angle(n1, n2)), d = p2 - p1, which no rigid motion changes. The model's pairs are hashed by their quantised
feature. A scene point taken as a reference, paired with its neighbours, votes for (model point, alpha): the
model point it would be and the rotation alpha about its normal that brings the pair onto a model pair. The
most voted (model point, alpha) of each reference is one pose; poses close to one another are merged, votes
summed, and the best become the starts of the usual coarse fit (``search._coarse``). Lengths [m], angles
[rad].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from services.recognition.config import SearchConfig
from services.recognition.hypotheses import farthest_points
from services.recognition.nn import Index
from services.recognition.nn import local_indices as _local
from services.recognition.preprocess import Scene, voxel_downsample

__all__ = ["PPFModel", "ppf_hypotheses", "ppf_seeds", "screen_starts"]

_X = np.array([1.0, 0.0, 0.0])


def _to_x(normals: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations taking each unit normal onto +x (Rodrigues about n x x; n = -x: a half turn
    about z)."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    axis = np.cross(n, _X)
    s = np.linalg.norm(axis, axis=1)
    c = n[:, 0]
    k = np.where(s[:, None] > 1e-9, axis / np.maximum(s, 1e-12)[:, None], np.array([0.0, 0.0, 1.0]))
    K = np.zeros((len(n), 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    sin = np.where(s > 1e-9, s, 0.0)
    cos = np.where(s > 1e-9, c, np.sign(c))  # parallel: identity, antiparallel: a half turn about z
    return np.eye(3) + sin[:, None, None] * K + (1 - cos)[:, None, None] * (K @ K)


def _features(p1, n1, p2, n2, dist_step: float, angle_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Quantised features (N, 4) as one int64 key each, and the distances (N,)."""
    d = p2 - p1
    dist = np.linalg.norm(d, axis=1)
    u = d / np.maximum(dist, 1e-12)[:, None]

    def angle(a, b):
        return np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0))

    n_angle = int(np.ceil(np.pi / angle_step)) + 1
    q = np.column_stack([dist / dist_step, angle(n1, u) / angle_step, angle(n2, u) / angle_step,
                         angle(n1, n2) / angle_step]).astype(np.int64)
    return ((q[:, 0] * n_angle + q[:, 1]) * n_angle + q[:, 2]) * n_angle + q[:, 3], dist


def _alpha(R_to_x: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """The angle about x of (p2 - p1) once p1's normal is on x: (N,) in (-pi, pi]."""
    v = np.einsum("nij,nj->ni", R_to_x, p2 - p1)
    return np.arctan2(-v[:, 2], v[:, 1])


class PPFModel(NamedTuple):
    """A model's hashed point pairs: oriented points (M, 3) x2 in the model frame, each point's rotation onto
    +x (M, 3, 3), and the pairs sorted by key: ``keys`` (P,), ``first`` (P,) the pair's first point, ``alpha``
    (P,); ``diameter_m``, the quantisation steps."""

    points: np.ndarray
    normals: np.ndarray
    to_x: np.ndarray
    keys: np.ndarray
    first: np.ndarray
    alpha: np.ndarray
    diameter_m: float
    dist_step_m: float
    angle_step_rad: float

    @classmethod
    def build(cls, model, spacing_m: float, angle_step_rad: float = np.radians(12.0),
              seed: int = 0) -> PPFModel:
        """From ``model.sample_surface(spacing_m)``; the distance step is the spacing."""
        p, n = model.sample_surface(spacing_m, seed)
        p, n = np.asarray(p, float), np.asarray(n, float)
        diameter = 2.0 * float(model.bounding_radius_m)
        i, j = np.meshgrid(np.arange(len(p)), np.arange(len(p)), indexing="ij")
        keep = i != j
        i, j = i[keep], j[keep]
        keys, dist = _features(p[i], n[i], p[j], n[j], spacing_m, angle_step_rad)
        near = dist <= diameter
        i, j, keys = i[near], j[near], keys[near]
        R = _to_x(n)
        alpha = _alpha(R[i], p[i], p[j])
        order = np.argsort(keys, kind="stable")
        return cls(p, n, R, keys[order], i[order], alpha[order], diameter, float(spacing_m), float(angle_step_rad))


def _pose(R_sx: np.ndarray, s: np.ndarray, R_mx: np.ndarray, m: np.ndarray, alpha: float) -> np.ndarray:
    """T_base_object with model point m (normal on x by R_mx) on scene point s (by R_sx), turned by alpha
    about the common normal: T = (R_sx^T, s) Rx(alpha) (R_mx, -R_mx m)."""
    c, a = np.cos(alpha), np.sin(alpha)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -a], [0.0, a, c]])
    R = R_sx.T @ Rx @ R_mx
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, s - R @ m
    return T


def ppf_seeds(points: np.ndarray, normals: np.ndarray, model: PPFModel, n_refs: int, rng: np.random.Generator,
              max_poses: int = 24, max_neighbours: int = 400, alpha_bins: int = 30,
              merge_m: float | None = None, merge_rad: float = np.radians(25.0),
              max_bin: int = 0) -> list[np.ndarray]:
    """Hypotheses T_base_object (best voted first, at most ``max_poses``) for ``model`` from the scene's
    oriented points (N, 3) x2 [m]: ``n_refs`` reference points (a seeded random subset), each paired with up
    to ``max_neighbours`` of its neighbours within the model's diameter."""
    if len(points) < 10 or len(model.keys) == 0:
        return []
    # references spread evenly over the scene (farthest-point sampling): a small part in a mixed pile gets its
    # share, where a random subset can miss it
    refs = np.sort(farthest_points(points, min(n_refs, len(points)), rng))
    nb, _ = Index(points).radius(points[refs], model.diameter_m, max_neighbours)
    r_loc, col = np.nonzero(nb >= 0)
    j = nb[r_loc, col]
    i = refs[r_loc]
    keep = i != j
    r_loc, i, j = r_loc[keep], i[keep], j[keep]
    keys, _ = _features(points[i], normals[i], points[j], normals[j], model.dist_step_m, model.angle_step_rad)
    R_sx = _to_x(normals[refs])
    alpha_s = _alpha(R_sx[r_loc], points[i], points[j])
    # every model pair with the same key: its first point and alpha vote, with this scene pair's alpha
    lo = np.searchsorted(model.keys, keys, side="left")
    hi = np.searchsorted(model.keys, keys, side="right")
    count = hi - lo
    if max_bin > 0:  # a feature shared by very many model pairs (two points of one flat face) says little
        count = np.where(count > max_bin, 0, count)
    if count.sum() == 0:
        return []
    pair = np.repeat(np.arange(len(keys)), count)
    entry = np.repeat(lo - np.concatenate([[0], np.cumsum(count)[:-1]]), count) + np.arange(count.sum())
    step = 2 * np.pi / alpha_bins
    a_bin = np.round((model.alpha[entry] - alpha_s[pair]) / step).astype(np.int64) % alpha_bins
    n_m = len(model.points)
    votes = np.bincount((r_loc[pair] * n_m + model.first[entry]) * alpha_bins + a_bin,
                        minlength=len(refs) * n_m * alpha_bins).reshape(len(refs), n_m * alpha_bins)
    best = votes.argmax(axis=1)
    score = votes[np.arange(len(refs)), best]
    order = [int(r) for r in np.argsort(-score, kind="stable") if score[r] > 0]
    if not order:
        return []
    poses = []
    for r in order:
        m_idx, a_idx = divmod(int(best[r]), alpha_bins)
        poses.append(_pose(R_sx[r], points[refs[r]], model.to_x[m_idx], model.points[m_idx], a_idx * step))
    poses = np.array(poses)
    # merge poses close to one another (greedily, best voted first; votes summed), ranked by their total
    merge_m = 0.1 * model.diameter_m if merge_m is None else merge_m
    votes_of = score[order].astype(float)
    t, R = poses[:, :3, 3], poses[:, :3, :3]
    near = np.linalg.norm(t[:, None] - t[None], axis=2) < merge_m
    cos = (np.einsum("aij,bij->ab", R, R) - 1.0) / 2.0  # cos of the angle between the rotations
    close = near & (cos > np.cos(merge_rad))
    left = np.ones(len(poses), dtype=bool)
    groups = []
    for k in range(len(poses)):
        if left[k]:
            members = close[k] & left
            left &= ~members
            groups.append((votes_of[members].sum(), k))
    groups.sort(key=lambda g: -g[0])
    return [poses[k] for _, k in groups[:max_poses]]


def ppf_hypotheses(mid: str, ppf: PPFModel, scene: Scene, where: np.ndarray, n_refs: int, cfg: SearchConfig,
                    rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
    """PPF starts for model ``mid`` from the search points of the mask ``where``, thinned to the model's
    sampling (the feature quantisation's distance step)."""
    idx = np.flatnonzero(where)
    if len(idx) < cfg.min_inliers:
        return []
    thin, _ = voxel_downsample(scene.points[idx], scene.origins[idx], ppf.dist_step_m)
    near, _ = Index(scene.points[idx]).nearest(thin)
    sel = idx[near]
    poses = ppf_seeds(scene.points[sel], scene.normals[sel], ppf, n_refs, rng, max_poses=cfg.ppf_poses,
                      max_neighbours=cfg.ppf_max_neighbours, max_bin=cfg.ppf_max_bin)
    return [(mid, T) for T in poses]


def screen_starts(hyps: list[tuple[str, np.ndarray]], clouds: dict, sp: np.ndarray, models: dict, keep: int,
            dist_m: float, rng: np.random.Generator, extra: int = 0, floor: int = 0) -> list[tuple[str, np.ndarray]]:
    """The starts with the most thinned points within ``dist_m`` of their surface as they are, as a share of
    the model's surface samples (the coarse fit costs a few ms a start; most PPF starts of a crowded scene
    are poor), ranked over every model together: ``keep`` of them, and ``extra`` more per further model,
    each model keeping at least ``floor`` (its best). A mixed pile of four parts holds no more parts than a
    pile of one: a budget per model spent four budgets on it (mixed piles 2.5x slower than single ones)."""
    mids = list(dict.fromkeys(m for m, _ in hyps))
    budget = keep + extra * max(0, len(mids) - 1)
    if len(hyps) <= budget:
        return list(hyps)
    share = np.zeros(len(hyps))
    for k, (mid, T) in enumerate(hyps):
        mc = clouds[mid][0]
        near = _local(sp, T[:3, 3], models[mid].bounding_radius_m + 0.01, len(sp), rng)
        _, d = mc.index.nearest((sp[near] - T[:3, 3]) @ T[:3, :3])
        share[k] = np.count_nonzero(d < dist_m) / len(mc.points)
    order = np.argsort(-share, kind="stable")
    chosen = np.zeros(len(hyps), bool)
    for mid in mids:  # each model's best few first
        chosen[[k for k in order if hyps[k][0] == mid][:floor]] = True
    for k in order:
        if chosen.sum() >= budget:
            break
        chosen[k] = True
    return [hyps[k] for k in np.flatnonzero(chosen)]
