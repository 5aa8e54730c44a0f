"""Non-maximum suppression of symmetric duplicates, greedy selection by explained points, canonical order.

Canonical roll: every reported pose is ``model.canonical_pose(T)`` from ``common.parts`` — with an
end-for-end flip, z points up (ties by x then y); a cylinder's x is the unit vector perpendicular to z
nearest base +x; a pillar's x is the face normal nearest to up. Detections are ordered upper first (highest
centre z first), as the paper picks the upper object first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.recognition.score import symmetry_rotations
from services.recognition.verify import deep_inside

__all__ = ["Candidate", "greedy_select", "nms", "prune_explained", "same_object"]


@dataclass
class Candidate:
    """A fitted hypothesis with its evidence (``explained``: indices into the search cloud)."""

    model_id: str
    T: np.ndarray
    explained: np.ndarray
    support: float
    see_through: float
    score: float


def same_object(a: Candidate, b: Candidate, dist_m: float, angle_deg: float, symmetry=None) -> bool:
    """Same model, centres within ``dist_m`` [m], and z axes within ``angle_deg`` (up to the flip: the
    primitives); with the part's ``symmetry`` (a part of any shape), the whole rotations within
    ``angle_deg`` modulo its symmetries."""
    if a.model_id != b.model_id or np.linalg.norm(a.T[:3, 3] - b.T[:3, 3]) > dist_m:
        return False
    if symmetry is None:
        return abs(float(a.T[:3, 2] @ b.T[:3, 2])) > np.cos(np.radians(angle_deg))
    cos = (np.einsum("ij,kij->k", a.T[:3, :3], b.T[:3, :3] @ symmetry_rotations(symmetry)) - 1.0) / 2.0
    return bool(cos.max() > np.cos(np.radians(angle_deg)))


def nms(cands: list[Candidate], dist_m: float = 0.012, angle_deg: float = 12.0,
        symmetries: dict | None = None) -> list[Candidate]:
    """Keep the best-scoring candidate of each group of duplicates; ``symmetries``: model id -> symmetry of
    the parts compared by their whole rotation (``same_object``)."""
    symmetries = symmetries or {}
    kept: list[Candidate] = []
    for c in sorted(cands, key=lambda c: -c.score):
        if not any(same_object(c, k, dist_m, angle_deg, symmetries.get(c.model_id)) for k in kept):
            kept.append(c)
    return kept


def prune_explained(cands: list[Candidate], same_share: float = 0.5, other_share: float = 0.85) -> list[Candidate]:
    """Drop a candidate whose explained points were mostly explained by better ones already: more than
    ``same_share`` by the same model (a shifted duplicate), more than ``other_share`` by another model."""
    if not cands:
        return []
    n = 1 + max((int(c.explained.max()) for c in cands if len(c.explained)), default=0)
    claimed: dict[str, np.ndarray] = {}
    kept: list[Candidate] = []
    for c in sorted(cands, key=lambda c: -c.score):
        own = claimed.setdefault(c.model_id, np.zeros(n, bool))
        others = np.zeros(n, bool)
        for k, v in claimed.items():
            if k != c.model_id:
                others |= v
        m = max(1, len(c.explained))
        if own[c.explained].sum() > same_share * m or others[c.explained].sum() > other_share * m:
            continue
        kept.append(c)
        own[c.explained] = True
    return kept


def greedy_select(cands: list[Candidate], models: dict, min_inliers: int, max_penetration: float,
                  max_objects: int, keep_share: float = 0.6, penetration_m: float = 0.004) -> list[Candidate]:
    """Take candidates by score; each must still explain ``min_inliers`` points (and ``keep_share`` of its
    own) that no earlier pick explained, and must not put more than ``max_penetration`` of its surface
    inside an earlier pick."""
    chosen: list[Candidate] = []
    n = 1 + max((int(c.explained.max()) for c in cands if len(c.explained)), default=0)
    claimed = np.zeros(n, bool)
    for c in sorted(cands, key=lambda c: -c.score):
        if len(chosen) >= max_objects:
            break
        own = c.explained[~claimed[c.explained]]
        if len(own) < max(min_inliers, keep_share * len(c.explained)):
            continue
        if chosen and _penetration(c, chosen, models, penetration_m) > max_penetration:
            continue
        chosen.append(c)
        claimed[own] = True
    return chosen


def _penetration(c: Candidate, chosen: list[Candidate], models: dict, depth_m: float) -> float:
    p, _ = models[c.model_id].sample_surface(0.006, 0)
    q = np.asarray(p) @ c.T[:3, :3].T + c.T[:3, 3]
    inside = np.zeros(len(q), bool)
    for k in chosen:
        m = models[k.model_id]
        inside |= deep_inside(m, (q - k.T[:3, 3]) @ k.T[:3, :3], depth_m)
    return float(inside.mean())
