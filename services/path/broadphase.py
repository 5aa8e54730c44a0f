"""The numpy broad phase of the path checker: which (configuration, robot part, obstacle) triples and which
(configuration, part pair) pairs are close enough to need an exact coal test, and the exact table test.

Level 0: one bounding sphere per part against a coarse distance grid of everything (``nearfield.NearGrid``).
Level 1: the survivors against each item's box. Level 2: the part's sphere cover (``sphere_cover``: a few
spheres along its axis whose union holds it) against the boxes and, for a cloud, against the occupied cells
its bounding sphere reaches (the cells' boxes hold every octree leaf: their points' box grown by one voxel);
part pairs likewise. Lengths [m].
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.collision.environment import EnvItem
from services.path.nearfield import NearGrid
from services.path.robot_parts import Part, link_poses

__all__ = ["Broadphase", "Candidates", "part_arrays", "sphere_cover"]


class _LowestZ:
    """The lowest z [m] of every part (N, P) from its pose T (N, P, 4, 4), exact, vectorised over kinds:
    a box reaches sum_k |R_zk| h_k below its centre, a capsule |R_zz| h + r, a cylinder
    |R_zz| h + r sqrt(1 - R_zz^2); a convex piece (a held mesh part) its lowest vertex."""

    def __init__(self, parts: list[Part]):
        prim = [p.kind != "convex" for p in parts]
        self.half = np.array([p.size if p.kind == "box" else (0.0, 0.0, 0.0) for p in parts])
        self.h = np.array([p.size[1] if p.kind not in ("box", "convex") else 0.0 for p in parts])
        self.r_cap = np.array([p.size[0] if p.kind == "capsule" else 0.0 for p in parts])
        self.r_cyl = np.array([p.size[0] if p.kind == "cylinder" else 0.0 for p in parts])
        self.convex = [(i, p.piece.vertices.T.copy()) for i, p in enumerate(parts) if not prim[i]]

    def __call__(self, T: np.ndarray) -> np.ndarray:
        R2 = np.abs(T[..., 2, :3])
        zz = R2[..., 2]
        out = (T[..., 2, 3] - np.einsum("npk,pk->np", R2, self.half) - zz * self.h - self.r_cap
               - self.r_cyl * np.sqrt(np.maximum(1.0 - zz * zz, 0.0)))
        for i, VT in self.convex:
            out[..., i] = T[..., i, 2, 3] + (T[..., i, 2, :3] @ VT).min(axis=-1)
        return out


@lru_cache(maxsize=256)
def sphere_cover(kind: str, size: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Spheres covering a primitive (centres (K, 3) in its frame, radii (K,)) [m]: centres along its long
    axis at spacing s, radius sqrt(cross-section half-diagonal^2 + (s/2)^2), so the union holds it."""
    if kind in ("box", "convex"):  # a convex piece: its bounding box's cover (``size`` its half extents)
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


class _PartArrays(NamedTuple):
    """What the broad phase precomputes of a part list (shared by every checker of the same parts)."""

    radii: np.ndarray
    s_local: np.ndarray
    s_r: np.ndarray
    lowest: _LowestZ
    links: np.ndarray
    T_lp: np.ndarray
    W: np.ndarray


def _pose_matrix(links: np.ndarray, T_lp: np.ndarray, n_links: int = 8) -> np.ndarray:
    """(4 L, 4 P) block matrix that turns link poses into part poses in one product: row (link l, j),
    column (part p, k) holds T_lp[p, j, k] where part p is on link l, zeros elsewhere (exact: a sum with
    zeros is the four-term sum)."""
    W = np.zeros((n_links, 4, len(links), 4))
    for p, link in enumerate(links):
        W[link, :, p, :] = T_lp[p]
    return W.reshape(4 * n_links, 4 * len(links))


_PART_CACHE: dict[tuple, _PartArrays] = {}


def _part_key(p: Part) -> tuple:
    shape = p.piece.vertices.tobytes() if p.piece is not None else b""  # a convex piece by its vertices
    return p.name, p.link, p.kind, p.size, p.radius_m, p.T_link_part.tobytes(), shape, p.table_slack_m


def part_key(parts: list[Part]) -> tuple:
    """The parts' values as a hashable key."""
    return tuple(_part_key(p) for p in parts)


def part_arrays(parts: list[Part], key: tuple | None = None) -> _PartArrays:
    """The parts' bounding radii, padded sphere covers (homogeneous centres (P, K, 4), radii (P, K)), lowest-z
    evaluator, link indices and link-to-part frames, cached by the parts' values (a request builds four to
    six checkers of mostly the same parts)."""
    key = part_key(parts) if key is None else key
    got = _PART_CACHE.get(key)
    if got is None:
        cover = [_padded_cover(p.kind, p.size) for p in parts]
        k = max(len(r) for _, r in cover)  # a long thin piece (a plate's edge) needs more than _K spheres
        cover = [(c[np.minimum(np.arange(k), len(r) - 1)], r[np.minimum(np.arange(k), len(r) - 1)])
                 for c, r in cover]
        links = np.array([p.link for p in parts])
        T_lp = np.stack([p.T_link_part for p in parts])
        got = _PartArrays(np.array([p.radius_m for p in parts]), np.stack([c for c, _ in cover]),
                          np.stack([r for _, r in cover]), _LowestZ(parts), links, T_lp, _pose_matrix(links, T_lp))
        if len(_PART_CACHE) >= 64:  # bounded: held objects make new keys
            _PART_CACHE.clear()
        _PART_CACHE[key] = got
    return got


class Broadphase:
    """Precomputed arrays of ``parts`` against ``env``; ``allowed`` (P, E) masks pairs never checked,
    ``pairs`` (K, 2) part pairs checked against each other, ``table_z`` [m] the plane to stay above."""

    def __init__(self, parts: list[Part], env: list[EnvItem], allowed: np.ndarray, pairs: np.ndarray,
                 table_parts: np.ndarray, table_z: float, grid: NearGrid | None = None):
        self.n_env, self.pairs, self.allowed = len(env), pairs, allowed
        self.grid = grid if grid is not None else NearGrid(env)
        self.table_parts, self.table_z = table_parts, table_z
        slack = np.array([p.table_slack_m for p in parts], dtype=float)
        self._slack = slack if slack.any() else None  # a thin held piece's (``robot_parts.Part``)
        self.key = part_key(parts)
        pa = part_arrays(parts, self.key)
        self.radii, self.s_local, self.s_r, self.lowest, self.links, self.T_lp, self._W = pa
        self.lo = np.array([e.lo for e in env]).reshape(-1, 3)
        self.hi = np.array([e.hi for e in env]).reshape(-1, 3)
        # axis-first copies (3, E, 1): the box tests run over (3, E, M) arrays, candidates innermost
        self._loT, self._hiT = self.lo.T[:, :, None].copy(), self.hi.T[:, :, None].copy()
        self._allowedT = np.ascontiguousarray(allowed.T)
        self._r2, self._sr2 = self.radii ** 2, self.s_r ** 2
        self._s_localT = np.ascontiguousarray(self.s_local.transpose(0, 2, 1))  # (P, 4, K)
        self.cells = [(i, e.cells_lo, e.cells_hi, e.cells_lo.T[:, None, :].copy(), e.cells_hi.T[:, None, :].copy())
                      for i, e in enumerate(env) if e.cells_lo is not None]

    def poses(self, Q: np.ndarray, links: np.ndarray | None = None) -> np.ndarray:
        """Part poses (N, P, 4, 4) for configurations ``Q`` (N, 6) [rad] (``links``: their link poses, if
        known): one matrix product of all link poses with the parts' block matrix (a view, part-major)."""
        L = link_poses(Q) if links is None else links
        n, P = len(L), len(self.links)
        return (L.transpose(0, 2, 1, 3).reshape(4 * n, -1) @ self._W).reshape(n, 4, P, 4).transpose(0, 2, 1, 3)

    def table(self, T: np.ndarray) -> np.ndarray:
        low = self.lowest(T)
        if self._slack is not None:
            low = low + self._slack
        return (low < self.table_z) & self.table_parts

    def near(self, T: np.ndarray) -> np.ndarray:
        """Level 0: (N, P) whether each part's bounding sphere may touch any item (the coarse grid)."""
        return self.grid.near(T[..., :3, 3], self.radii)

    def candidates(self, T: np.ndarray, table: np.ndarray, near: np.ndarray | None = None,
                   cfgs: np.ndarray | None = None) -> Candidates:
        """The triples and pairs that need an exact test, for part poses ``T`` (``near``: level 0 if
        already known), of the configurations ``cfgs`` only if given (indices into ``T``)."""
        if near is None:
            near = self.near(T if cfgs is None else T[cfgs])
        elif cfgs is not None:
            near = near[cfgs]
        c = T[..., :3, 3]
        ui, up = np.nonzero(near)  # in the order of ``cfgs`` (the callers' check order), then part
        if cfgs is not None:
            ui = cfgs[ui]
        ci, cp, ce = self._env_candidates(T, c, ui, up)
        si, sk = self._pair_candidates(T, c, cfgs)
        part = np.concatenate([cp, self.pairs[sk, 0] if len(sk) else sk])
        return Candidates(T, table, np.concatenate([ci, si]), part, np.concatenate([ce, self.n_env + sk]))

    def _env_candidates(self, T: np.ndarray, c: np.ndarray, ui: np.ndarray,
                        up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(configuration, part, env item) triples: bounding spheres vs the coarse grid (level 0), then vs
        the items' boxes, then the sphere covers vs the boxes and, for a cloud, vs its occupied cells that
        the bounding sphere reaches; ``ui``, ``up``: the (configuration, part) pairs level 0 kept."""
        if not len(ui):
            return ui, up, up
        x = c[ui, up].T[:, None, :]  # (3, 1, M)
        d = np.minimum(np.maximum(x, self._loT), self._hiT) - x  # (3, E, M)
        near = ((d * d).sum(axis=0) <= self._r2[up]) & self._allowedT[:, up]  # (E, M)
        mi, ce = np.nonzero(near.T)  # candidate-major, as the callers' order needs
        ci, cp = ui[mi], up[mi]
        if not len(ci):
            return ci, cp, ce
        sc = T[ci, cp, :3, :] @ self._s_localT[cp]  # (M, 3, k): the covers' centres
        d = np.maximum(self.lo[ce][:, :, None] - sc, 0) + np.maximum(sc - self.hi[ce][:, :, None], 0)
        keep = ((d * d).sum(axis=1) <= self._sr2[cp]).any(axis=1)
        for e, clo, chi, cloT, chiT in self.cells:  # a cloud candidate's cover must reach one of the cells near it
            cl = np.flatnonzero(keep & (ce == e))
            if len(cl):
                x = c[ci[cl], cp[cl]].T[:, :, None]  # (3, M, 1)
                d = np.minimum(np.maximum(x, cloT), chiT) - x  # (3, M, C)
                m, cc = np.nonzero((d * d).sum(axis=0) <= self._r2[cp[cl]][:, None])
                s = sc[cl[m]]  # (P, 3, k): the covers of the (candidate, nearby cell) pairs
                d = np.maximum(clo[cc][:, :, None] - s, 0) + np.maximum(s - chi[cc][:, :, None], 0)
                ok = np.zeros(len(cl), dtype=bool)
                ok[m[((d * d).sum(axis=1) <= self._sr2[cp[cl[m]]]).any(axis=1)]] = True
                keep[cl] = ok
        return ci[keep], cp[keep], ce[keep]

    def _pair_candidates(self, T: np.ndarray, c: np.ndarray,
                         cfgs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(configuration, pair) of the part pairs whose sphere covers overlap (of ``cfgs`` only if given,
        in their order)."""
        si = sk = np.zeros(0, dtype=int)
        if len(self.pairs):
            a, b = self.pairs[:, 0], self.pairs[:, 1]
            cc = c if cfgs is None else c[cfgs]
            si, sk = np.nonzero(np.linalg.norm(cc[:, a] - cc[:, b], axis=-1) <= self.radii[a] + self.radii[b])
            if cfgs is not None:
                si = cfgs[si]
            if len(si):
                pa, pb = self.pairs[sk, 0], self.pairs[sk, 1]
                ca = T[si, pa, :3, :] @ self._s_localT[pa]  # (M, 3, k)
                cb = T[si, pb, :3, :] @ self._s_localT[pb]
                d = ca[:, :, :, None] - cb[:, :, None]  # (M, 3, k, k)
                dist = np.sqrt((d * d).sum(axis=1))
                keep = (dist <= self.s_r[pa][:, :, None] + self.s_r[pb][:, None]).any(axis=(1, 2))
                si, sk = si[keep], sk[keep]
        return si, sk
