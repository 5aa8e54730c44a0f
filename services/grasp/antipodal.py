"""A mesh part's own grasp set for the two-finger hand: antipodal grasps sampled on its surface, checked
against the part itself, ranked by a quality, in the model frame. ``binpick part add`` stores the set in the
part's ``grasps.json``; the grasp service samples one at first use for a part without (``grasp_set``).

1. ``n_samples`` surface points (area-weighted, from ``seed``) are first contacts; the closing line runs
   along each one's inward normal. Every point where the line leaves the part within the stroke (across a
   wall, or across several walls and the gaps between them) is a second contact, kept when its normal lies
   within the friction cone of the line (half-angle atan(friction)).
2. The TCP halfway between the contacts, Y_E along the line, ``n_approaches`` directions Z_E about it.
3. The finger pads measured on the mesh (``mesh_grip.pads``): both fingers touch; the contacts are the
   pair's (no other surface under a finger before it); the width plus the clearance each side fits the
   stroke; no part where a finger is at full opening (any opening the service picks is then clear); both
   contact patches at least ``min_patch_m2`` and their mean normals within the cone. The TCP is centred
   between the contacts the pads found.
4. The palm and the LRF housing, swept along the approach, clear of the part's convex pieces, with the hand
   each way round (X_E and -X_E: the LRF on either side); and, for each grasp about to be kept, no point of
   the part's surface (~0.6 mm apart) where a finger is, grown by the margin (``mesh_grip.fingers_clear``:
   what the pads' 5 mm grid of rays can miss between its rays, a sliver of an edge beside a finger).
5. Quality in [0, 1], the weighted mean (``AntipodalConfig.weights``) of: friction alignment, 1 - (the
   larger patch angle) / (the cone's half-angle); the contact patches, the smaller of the two sides'
   min(1, area / ``patch_area_ref_m2``) x flatness; closeness to the centre of mass, 1 - min(1, distance /
   the part's bounding radius); room for the approach, min(1, the palm's distance from the part /
   ``room_ref_m``) x min(1, the stroke left each side of the part / ``finger_room_m``). Best first; a
   grasp whose TCP lies within ``distinct_m`` of a better one's and whose hand is turned less than
   ``distinct_rad`` from it is a duplicate; at most ``max_grasps`` are kept.

Deterministic given ``seed``. Lengths [m], angles [rad].
"""

from __future__ import annotations

import math
import time
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.parts import PartGrasp
from common.robot import GRIPPER
from services.grasp.config import AntipodalConfig
from services.grasp.mesh_grip import PartShape, fingers_clear, hand_in_part, pads, palm_room, part_shape

__all__ = ["GraspSampling", "grasp_set", "sample_grasp_set", "sample_part_grasps", "valid_grasps"]

_EPS = 1e-5  # rays start this far outside their own contact [m]
_MIN_WIDTH_M = 0.001  # thinner than this is no grasp [m]
_FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])  # the hand turned half round about Z_E


class GraspSampling(NamedTuple):
    """A sampling's grasps (best first) and its figures: surface points, how many of them found no second
    contact (by reason), contact pairs, hand poses (pairs x approaches x both ways round), how many poses
    each check dropped (in check order: the kept and the dropped poses add up to ``n_poses``), wall time
    [s]."""

    grasps: list[PartGrasp]
    n_samples: int
    dropped_points: dict[str, int]
    n_pairs: int
    n_poses: int
    dropped: dict[str, int]
    time_s: float

    def summary(self) -> str:
        """One line: sampled, kept, and why the rest was dropped."""
        def why(d: dict[str, int]) -> str:
            return ", ".join(f"{k} {v}" for k, v in d.items() if v) or "none"

        q = f" (quality {self.grasps[0].quality:.2f}..{self.grasps[-1].quality:.2f})" if self.grasps else ""
        return (f"{len(self.grasps)} grasps kept{q} of {self.n_poses} hand poses on {self.n_pairs} antipodal "
                f"contact pairs from {self.n_samples} surface points in {self.time_s:.2f} s; points without a "
                f"pair: {why(self.dropped_points)}; poses dropped: {why(self.dropped)}")


def _surface(shape: PartShape, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-weighted random surface points (n, 3) and their triangles' outward normals (n, 3)."""
    v, f = shape.vertices, shape.triangles
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(f), size=n, p=area / area.sum())
    u, w = rng.random(n), rng.random(n)
    out = u + w > 1
    u[out], w[out] = 1 - u[out], 1 - w[out]
    return a[idx] + u[:, None] * (b[idx] - a[idx]) + w[:, None] * (c[idx] - a[idx]), shape.normals[idx]


def _pairs(shape: PartShape, p: np.ndarray, n: np.ndarray, w_max: float, cos_cone: float, dropped: dict):
    """Antipodal pairs from first contacts ``p`` (S, 3) with normals ``n``: (first contact (P, 3), closing
    direction (P, 3) from it through the part, width (P,)) for every exit of the line within ``w_max``
    whose normal lies within the cone (see the module doc)."""
    import open3d as o3d

    d = -n
    rays = o3d.core.Tensor(np.concatenate([p + _EPS * n, d], axis=1).astype(np.float32))
    hits = shape.scene.list_intersections(rays)
    ray = hits["ray_ids"].numpy().astype(np.int64)
    t = hits["t_hit"].numpy().astype(float) - _EPS
    facing = np.einsum("ij,ij->i", shape.normals[hits["primitive_ids"].numpy().astype(np.int64)], d[ray])
    within = (facing > 0) & (t >= _MIN_WIDTH_M) & (t <= w_max)  # the line leaves the part within the stroke
    keep = within & (facing >= cos_cone)
    dropped["no opposite side within the stroke"] = len(p) - len(np.unique(ray[within]))
    dropped["opposite side outside the friction cone"] = len(np.unique(ray[within])) - len(np.unique(ray[keep]))
    order = np.lexsort((t[keep], ray[keep]))
    r, w = ray[keep][order], t[keep][order]
    return p[r], d[r], w


def _poses(p: np.ndarray, d: np.ndarray, w: np.ndarray, k: int) -> np.ndarray:
    """TCP poses (P * k, 4, 4): halfway between the contacts, Y_E = ``d``, Z_E at k angles about it."""
    helper = np.eye(3)[np.argmin(np.abs(d), axis=1)]  # the base axis least along d
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(d, e1)
    th = 2 * np.pi * np.arange(k) / k
    Z = np.cos(th)[None, :, None] * e1[:, None] + np.sin(th)[None, :, None] * e2[:, None]  # (P, k, 3)
    Y = np.broadcast_to(d[:, None], Z.shape)
    T = np.zeros((len(p), k, 4, 4))
    T[..., :3, 0], T[..., :3, 1], T[..., :3, 2] = np.cross(Y, Z), Y, Z
    T[..., :3, 3] = (p + 0.5 * w[:, None] * d)[:, None]
    T[..., 3, 3] = 1.0
    return T.reshape(-1, 4, 4)


def _drop(dropped: dict, reason: str, bad: np.ndarray, weight: int = 1) -> np.ndarray:
    dropped[reason] = dropped.get(reason, 0) + weight * int(bad.sum())
    return ~bad


def _geometry_ok(pd, w: np.ndarray, cfg: AntipodalConfig, dropped: dict) -> np.ndarray:
    """Mask of the poses whose pads (``mesh_grip.Pads``) touch the pair's contacts of width ``w`` first,
    fit the stroke and find no part where a finger opens; the others counted (twice: both ways round)."""
    reach = np.maximum(pd.reach, 0.5 * w[:, None])  # the pair's own contacts, whatever the grid saw
    ok = _drop(dropped, "another surface under a finger first", (reach > 0.5 * w[:, None] + cfg.contact_tol_m
                                                                 ).any(axis=1), 2)
    ok &= _drop(dropped, "too wide", ok & (reach.sum(axis=1) + 2 * cfg.min_clearance_m > GRIPPER.max_opening), 2)
    ok &= _drop(dropped, "part where a finger opens", ok & np.isfinite(pd.limit).any(axis=1), 2)
    return ok


def _distinct(T: np.ndarray, order: np.ndarray, cfg: AntipodalConfig, clear) -> tuple[np.ndarray, int]:
    """Indices of ``order`` (best first) with the duplicates of better ones left out, at most max_grasps:
    greedy, each grasp kept suppressing every one within ``distinct_m`` and turned less than
    ``distinct_rad`` from it (the relation is symmetric: the same as testing each against those kept); a
    grasp that fails ``clear(i)`` is dropped before it suppresses any. (kept, how many failed)."""
    kept: list[int] = []
    failed = 0
    gone = np.zeros(len(T), dtype=bool)
    p, R = T[:, :3, 3], T[:, :3, :3]
    cos_lim = math.cos(cfg.distinct_rad)
    for i in order.tolist():
        if gone[i]:
            continue
        if not clear(i):
            gone[i] = True
            failed += 1
            continue
        kept.append(i)
        if len(kept) >= cfg.max_grasps:
            break
        d = p - p[i]
        near = np.flatnonzero(~gone & (np.einsum("kj,kj->k", d, d) <= cfg.distinct_m ** 2))
        cos = (np.einsum("kij,ij->k", R[near], R[i]) - 1.0) / 2.0  # the turn between the hands
        gone[near[cos > cos_lim]] = True
    return np.array(kept, dtype=int), failed


def sample_grasp_set(model, cfg: AntipodalConfig | None = None, seed: int = 0) -> GraspSampling:
    """The grasp set of ``model`` with its figures (see the module doc). ``model``: a ``MeshModel``, or any
    object with a watertight mesh in the model frame, ``vertices`` (V, 3) [m] and ``triangles`` (or
    ``faces``) (F, 3) outward, and ``convex_pieces`` (``ConvexPiece`` values; none: its convex hull)."""
    t0 = time.perf_counter()
    cfg = cfg or AntipodalConfig()
    shape = part_shape(model)
    g = GRIPPER
    cone = math.atan(cfg.friction)
    dropped: dict[str, int] = {}
    no_pair: dict[str, int] = {}
    p, n = _surface(shape, cfg.n_samples, seed)
    p, d, w = _pairs(shape, p, n, g.max_opening - 2 * cfg.min_clearance_m, math.cos(cone), no_pair)
    T = _poses(p, d, w, cfg.n_approaches)
    w = np.repeat(w, cfg.n_approaches)
    n_poses = 2 * len(T)
    # the pads on a grid twice as coarse first (its rays are a subset of the fine grid's: what it drops for
    # another surface, the width or a part where a finger opens, the fine grid drops too), then the fine grid
    coarse = pads(shape, T, cfg.margin_m, 2 * cfg.pad_step_m, cfg.contact_tol_m, cfg.pad_inset_m)
    ok = _geometry_ok(coarse, w, cfg, dropped)
    T, w = T[ok], w[ok]
    pd = pads(shape, T, cfg.margin_m, cfg.pad_step_m, cfg.contact_tol_m, cfg.pad_inset_m)
    ok = _geometry_ok(pd, w, cfg, dropped)
    reach = np.maximum(pd.reach, 0.5 * w[:, None])
    width = reach.sum(axis=1)
    ok &= _drop(dropped, "contact patch too small", ok & (pd.area < cfg.min_patch_m2).any(axis=1), 2)
    ok &= _drop(dropped, "contact outside the friction cone", ok & (pd.angle > cone).any(axis=1), 2)
    ok &= _drop(dropped, "the part only under the fingertip", ok & ~pd.deep.all(axis=1), 2)
    T, width, pd = T[ok], width[ok], pd._replace(**{f: getattr(pd, f)[ok] for f in pd._fields})
    T[:, :3, 3] += (0.5 * (reach[ok, 0] - reach[ok, 1]))[:, None] * T[:, :3, 1]  # centred between contacts
    both = np.concatenate([T, T @ _FLIP])  # each way round: the LRF on either side
    hit, names = hand_in_part(shape, both, cfg.margin_m)
    clear = np.ones(len(both), dtype=bool)
    for k, name in enumerate(names):
        clear &= _drop(dropped, f"{name} in the part along the approach", clear & hit[:, k])
    idx = np.flatnonzero(clear)
    src = idx % len(T)
    Tk = both[idx]
    friction = 1.0 - pd.angle[src].max(axis=1) / cone
    patch = (np.minimum(1.0, pd.area[src] / cfg.patch_area_ref_m2) * pd.flatness[src]).min(axis=1)
    centre = 1.0 - np.minimum(1.0, np.linalg.norm(Tk[:, :3, 3] - shape.centre_m, axis=1) / shape.radius_m)
    gap = np.full(len(T), np.inf)
    uniq = np.unique(src)
    gap[uniq] = palm_room(shape, T[uniq])  # the palm is the same either way round
    room = np.minimum(1.0, gap[src] / cfg.room_ref_m) * np.minimum(
        1.0, (g.max_opening - width[src]) / (2 * cfg.finger_room_m))
    wts = np.asarray(cfg.weights, dtype=float)
    quality = (np.column_stack([friction, patch, centre, room]) @ wts) / max(wts.sum(), 1e-12)
    order = np.lexsort((np.arange(len(idx)), -quality))
    keep, near = _distinct(Tk, order, cfg, lambda i: fingers_clear(shape, Tk[i], width[src[i]], cfg.margin_m,
                                                                    cfg.min_clearance_m))
    dropped["part beside a finger (surface points)"] = near
    dropped["duplicate or over the limit"] = len(idx) - len(keep) - near
    grasps = [PartGrasp(Tk[i].copy(), float(width[src[i]]), float(np.clip(quality[i], 0.0, 1.0))) for i in keep]
    return GraspSampling(grasps, cfg.n_samples, no_pair, len(p), n_poses, dropped, time.perf_counter() - t0)


def sample_part_grasps(model, cfg: AntipodalConfig | None = None, seed: int = 0) -> list[PartGrasp]:
    """The grasp set of ``model`` in its model frame, best first (see the module doc); what ``binpick part
    add`` stores in the part's grasps.json. ``sample_grasp_set`` gives the figures too."""
    return sample_grasp_set(model, cfg, seed).grasps


def valid_grasps(model, grasps, cfg: AntipodalConfig) -> list[PartGrasp]:
    """The ``grasps`` (model frame) whose pads, measured as the sampler measures them now, both touch with a
    patch of at least ``min_patch_m2`` within the friction cone, the part reaching ``pad_inset_m`` up each
    finger, centred within ``max_offcentre_m``: a stored set written by an older sampler loses the grasps
    that would slip."""
    if not grasps:
        return []
    T = np.stack([np.asarray(g.T_object_tcp, dtype=float) for g in grasps])
    pd = pads(part_shape(model), T, cfg.margin_m, cfg.pad_step_m, cfg.contact_tol_m, cfg.pad_inset_m)
    ok = (np.isfinite(pd.reach).all(axis=1) & (pd.area >= cfg.min_patch_m2).all(axis=1)
          & (pd.angle <= math.atan(cfg.friction)).all(axis=1) & pd.deep.all(axis=1)
          & (np.abs(pd.reach[:, 0] - pd.reach[:, 1]) / 2 <= cfg.max_offcentre_m))
    return [g for g, k in zip(grasps, ok.tolist(), strict=True) if k]


@lru_cache(maxsize=32)
def grasp_set(model, cfg: AntipodalConfig) -> tuple[PartGrasp, ...]:
    """The part's own grasp set (``model.grasps``, those still valid: ``valid_grasps``), or one sampled
    (seed 0) at first use when it has none; cached per model object and config."""
    own = tuple(getattr(model, "grasps", ()) or ())
    return tuple(valid_grasps(model, own, cfg)) if own else tuple(sample_part_grasps(model, cfg, 0))
