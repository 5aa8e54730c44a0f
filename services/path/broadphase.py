"""The numpy broad phase of the path checker: which (configuration, robot part, obstacle) triples and which
(configuration, part pair) pairs are close enough to need an exact coal test, and the exact table test.

Level 0: one bounding sphere per part against a coarse distance grid of everything (``nearfield``).
Level 1: the survivors against each item's box (and, for the cloud, each occupied cell). Level 2: the
part's sphere cover (``sphere_cover``: a few spheres along its axis whose union holds it) against the
boxes; part pairs likewise. Lengths [m].
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from services.path.environment import EnvItem
from services.path.nearfield import NearGrid
from services.path.robot_parts import Part, link_poses

__all__ = ["Broadphase", "Candidates", "sphere_cover"]


class _LowestZ:
    """The lowest z [m] of every part (N, P) from its pose T (N, P, 4, 4), exact, vectorised over kinds:
    a box reaches sum_k |R_zk| h_k below its centre, a capsule |R_zz| h + r, a cylinder
    |R_zz| h + r sqrt(1 - R_zz^2)."""

    def __init__(self, parts: list[Part]):
        self.half = np.array([p.size if p.kind == "box" else (0.0, 0.0, 0.0) for p in parts])
        self.h = np.array([p.size[1] if p.kind != "box" else 0.0 for p in parts])
        self.r_cap = np.array([p.size[0] if p.kind == "capsule" else 0.0 for p in parts])
        self.r_cyl = np.array([p.size[0] if p.kind == "cylinder" else 0.0 for p in parts])

    def __call__(self, T: np.ndarray) -> np.ndarray:
        R2 = np.abs(T[..., 2, :3])
        zz = R2[..., 2]
        return (T[..., 2, 3] - np.einsum("npk,pk->np", R2, self.half) - zz * self.h - self.r_cap
                - self.r_cyl * np.sqrt(np.maximum(1.0 - zz * zz, 0.0)))


@lru_cache(maxsize=256)
def sphere_cover(kind: str, size: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Spheres covering a primitive (centres (K, 3) in its frame, radii (K,)) [m]: centres along its long
    axis at spacing s, radius sqrt(cross-section half-diagonal^2 + (s/2)^2), so the union holds it."""
    if kind == "box":
        ax = int(np.argmax(size))
        half_len = size[ax]
        cross2 = sum(size[i] ** 2 for i in range(3) if i != ax)
    else:  # capsule / cylinder on z: (radius, half_length)
        ax, half_len, cross2 = 2, size[1], size[0] ** 2
    k = max(1, int(np.ceil(2 * half_len / max(np.sqrt(cross2), 1e-3))))
    t = np.linspace(-half_len, half_len, k + 1)
    centres = np.zeros((k + 1, 3))
    centres[:, ax] = t
    return centres, np.full(k + 1, np.sqrt(cross2 + (half_len / k) ** 2))


_K = 12  # spheres a part, padded (repeating the last)


@lru_cache(maxsize=256)
def _padded_cover(kind: str, size: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    c, r = sphere_cover(kind, size)
    idx = np.minimum(np.arange(max(_K, len(r))), len(r) - 1)
    return np.c_[c, np.ones(len(c))][idx], r[idx]


class Candidates(NamedTuple):
    """``T`` part poses (N, P, 4, 4); ``table`` (N, P) exact table contacts; candidate triples ``cfg``,
    ``part``, ``what`` (an env index, or ``n_env`` + a pair index for part pairs), all (M,)."""

    T: np.ndarray
    table: np.ndarray
    cfg: np.ndarray
    part: np.ndarray
    what: np.ndarray


class Broadphase:
    """Precomputed arrays of ``parts`` against ``env``; ``allowed`` (P, E) masks pairs never checked,
    ``pairs`` (K, 2) part pairs checked against each other, ``table_z`` [m] the plane to stay above."""

    def __init__(self, parts: list[Part], env: list[EnvItem], allowed: np.ndarray, pairs: np.ndarray,
                 table_parts: np.ndarray, table_z: float, grid: NearGrid | None = None):
        self.n_env, self.pairs, self.allowed = len(env), pairs, allowed
        self.grid = grid if grid is not None else NearGrid(env)
        self.table_parts, self.table_z = table_parts, table_z
        self.radii = np.array([p.radius_m for p in parts])
        cover = [_padded_cover(p.kind, p.size) for p in parts]
        self.s_local = np.stack([c for c, _ in cover])  # (P, K, 4) homogeneous sphere centres
        self.s_r = np.stack([r for _, r in cover])  # (P, K)
        self.lowest = _LowestZ(parts)
        self.links = np.array([p.link for p in parts])
        self.T_lp = np.stack([p.T_link_part for p in parts])
        self.lo = np.array([e.lo for e in env]).reshape(-1, 3)
        self.hi = np.array([e.hi for e in env]).reshape(-1, 3)
        clouds = [i for i, e in enumerate(env) if e.cells_lo is not None]
        self.cloud = clouds[0] if clouds else -1
        if clouds:
            self.clo, self.chi = env[self.cloud].cells_lo, env[self.cloud].cells_hi

    def poses(self, Q: np.ndarray) -> np.ndarray:
        """Part poses (N, P, 4, 4) for configurations ``Q`` (N, 6) [rad]."""
        return link_poses(Q)[:, self.links] @ self.T_lp[None]

    def table(self, T: np.ndarray) -> np.ndarray:
        return (self.lowest(T) < self.table_z) & self.table_parts

    def candidates(self, T: np.ndarray, table: np.ndarray) -> Candidates:
        """The triples and pairs that need an exact test, for part poses ``T``."""
        c = T[..., :3, 3]
        n, p = c.shape[:2]
        near = self.grid.near(c.reshape(-1, 3), np.tile(self.radii, n)).reshape(n, p)  # anything at all?
        ui, up = np.nonzero(near)
        x = c[ui, up][:, None]
        d = np.minimum(np.maximum(x, self.lo[None]), self.hi[None]) - x  # (M, E, 3)
        near = (np.einsum("mei,mei->me", d, d) <= (self.radii[up] ** 2)[:, None]) & self.allowed[up]
        mi, ce = np.nonzero(near)
        ci, cp = ui[mi], up[mi]
        if len(ci) and self.cloud >= 0:  # a cloud candidate must be near an occupied cell
            cl = np.flatnonzero(ce == self.cloud)
            if len(cl):
                x = c[ci[cl], cp[cl]][:, None]
                d = np.minimum(np.maximum(x, self.clo[None]), self.chi[None]) - x  # (M, C, 3)
                near = (np.einsum("mci,mci->mc", d, d) <= (self.radii[cp[cl]] ** 2)[:, None]).any(axis=1)
                keep = np.ones(len(ci), dtype=bool)
                keep[cl[~near]] = False
                ci, cp, ce = ci[keep], cp[keep], ce[keep]
        if len(ci):
            sc = np.einsum("mij,mkj->mki", T[ci, cp, :3, :], self.s_local[cp])  # (M, k, 3)
            d = np.maximum(self.lo[ce][:, None] - sc, 0) + np.maximum(sc - self.hi[ce][:, None], 0)
            keep = ((d * d).sum(-1) <= self.s_r[cp] ** 2).any(axis=1)
            ci, cp, ce = ci[keep], cp[keep], ce[keep]
        si = sk = np.zeros(0, dtype=int)
        if len(self.pairs):
            a, b = self.pairs[:, 0], self.pairs[:, 1]
            si, sk = np.nonzero(np.linalg.norm(c[:, a] - c[:, b], axis=-1) <= self.radii[a] + self.radii[b])
            if len(si):
                pa, pb = self.pairs[sk, 0], self.pairs[sk, 1]
                ca = np.einsum("mij,mkj->mki", T[si, pa, :3, :], self.s_local[pa])
                cb = np.einsum("mij,mkj->mki", T[si, pb, :3, :], self.s_local[pb])
                dist = np.linalg.norm(ca[:, :, None] - cb[:, None], axis=-1)  # (M, k, k)
                keep = (dist <= self.s_r[pa][:, :, None] + self.s_r[pb][:, None]).any(axis=(1, 2))
                si, sk = si[keep], sk[keep]
        part = np.concatenate([cp, self.pairs[sk, 0] if len(sk) else sk])
        return Candidates(T, table, np.concatenate([ci, si]), part, np.concatenate([ce, self.n_env + sk]))
