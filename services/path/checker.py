"""Collision checking of robot configurations against the scene: the interface the planner uses, and the
implementation on coal primitives (the cloud octree, fitted objects, bin walls, the table plane, self).

The planner only needs ``Checker``: ``check(q) -> CheckResult`` and ``check_many(Q) -> BatchCheck`` (a path's
dense configurations, stopping at the first collision). ``SceneChecker`` is a numpy broad phase (bounding
spheres of the parts against the environment's AABBs, the table as an exact lowest-point test) and a coal
narrow phase on the surviving pairs only, so configurations far from everything cost no coal call.
``common.collision.robot_check`` can replace it behind the same interface when it lands.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple, Protocol

import numpy as np

from common.collision.octree import CloudOctree
from common.collision.primitives import Obstacle, coal_geometry
from common.collision.results import CheckResult, Collision
from common.robot import ARM_SHAPES, HAND_SHAPES
from services.path.robot_parts import Part, link_poses

__all__ = ["BatchCheck", "Checker", "EnvItem", "SceneChecker", "check_order", "cloud_item", "describe",
           "obstacle_items", "sphere_cover"]


class EnvItem(NamedTuple):
    """A static obstacle: ``kind`` "cloud" or "obstacle", a coal ``geom`` at ``tf``, AABB ``lo``/``hi`` [m];
    a cloud also has the tight AABBs of its occupied grid cells (``cells_lo``/``cells_hi`` (C, 3)), so a
    part near the cloud's overall box but far from every point costs no octree call."""

    name: str
    kind: str
    geom: object
    tf: object
    lo: np.ndarray
    hi: np.ndarray
    cells_lo: np.ndarray | None = None
    cells_hi: np.ndarray | None = None


class BatchCheck(NamedTuple):
    """``collides``; ``index`` of the colliding configuration found (-1 if free); its ``result``;
    ``n_checked`` configurations looked at."""

    collides: bool
    index: int
    result: CheckResult
    n_checked: int


class Checker(Protocol):
    def check(self, q: np.ndarray) -> CheckResult: ...

    def check_many(self, Q: np.ndarray) -> BatchCheck: ...


def _tf(T: np.ndarray):
    import coal

    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def obstacle_items(obstacles: list[Obstacle]) -> list[EnvItem]:
    """Exact primitives (fitted objects, walls) with their world AABBs."""
    items = []
    for ob in obstacles:
        T = np.asarray(ob.T_base_obstacle, dtype=float)
        if ob.kind == "box":
            ext = np.abs(T[:3, :3]) @ np.asarray(ob.size, dtype=float)
        else:  # cylinder / capsule along local z
            r, h = ob.size[0], ob.size[1] + (ob.size[0] if ob.kind == "capsule" else 0.0)
            z = np.abs(T[:3, 2])
            ext = z * h + r * np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
        items.append(EnvItem(ob.name, "obstacle", coal_geometry(ob.kind, ob.size), _tf(T),
                             T[:3, 3] - ext, T[:3, 3] + ext))
    return items


def cloud_item(octree: CloudOctree, points: np.ndarray, cell_m: float = 0.08) -> EnvItem | None:
    """The cloud octree (None when the cloud is empty): its AABB and its occupied ``cell_m`` [m] grid cells'
    point AABBs, all grown by one voxel."""
    if len(points) == 0:
        return None
    r = octree.resolution_m
    cell = np.floor(points / cell_m).astype(np.int64)
    cell -= cell.min(axis=0)
    key = (cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]) * (cell[:, 2].max() + 1) + cell[:, 2]
    _, inv = np.unique(key, return_inverse=True)
    lo = np.full((inv.max() + 1, 3), np.inf)
    hi = np.full((inv.max() + 1, 3), -np.inf)
    np.minimum.at(lo, inv, points)
    np.maximum.at(hi, inv, points)
    return EnvItem("cloud", "cloud", octree.tree, _tf(np.eye(4)), points.min(axis=0) - r, points.max(axis=0) + r,
                   lo - r, hi + r)


@lru_cache(maxsize=512)
def check_order(n: int) -> np.ndarray:
    """Coarse-to-fine order of ``n`` path samples (every 16th first, then halving), so a blocked path is
    usually found blocked after a few checks."""
    rank = np.full(n, 5)
    for level, stride in enumerate((16, 8, 4, 2, 1)):
        idx = np.arange(0, n, stride)
        rank[idx] = np.minimum(rank[idx], level)
    order = np.lexsort((np.arange(n), rank))
    order.setflags(write=False)  # cached: shared by every caller
    return order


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
                - self.r_cyl * np.sqrt(np.clip(1.0 - zz * zz, 0.0, 1.0)))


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


@lru_cache(maxsize=1)
def _robot_self_checker():
    from common.collision.robot_check import RobotChecker

    return RobotChecker(None, (), table_z_m=None, self_collision=True)


class SceneChecker:
    """``parts`` of the robot against ``env`` items, the table plane z = ``table_z_m`` (parts of links
    ``table_exempt`` excepted: the base stands on it) and, with ``self_collision``, itself (the robot proper
    through ``common.collision.robot_check``; a held object against links at least 3 away), ``skip`` pairs
    (part name, env name) left out."""

    def __init__(self, parts: list[Part], env: list[EnvItem], table_z_m: float = 0.0,
                 table_margin_m: float = 0.002, self_collision: bool = True, table_exempt: tuple[int, ...] = (0, 1),
                 skip: tuple[tuple[str, str], ...] = ()):
        import coal

        self.parts, self.env = parts, env
        # (part name, env name) pairs never checked, e.g. the open fingers around the target they grasp
        self._allowed = np.array([[(p.name, e.name) not in skip for e in env] for p in parts],
                                 dtype=bool).reshape(len(parts), len(env))
        self.table_z = table_z_m + table_margin_m
        self._radii = np.array([p.radius_m for p in parts])
        cover = [_padded_cover(p.kind, p.size) for p in parts]
        self._s_local = np.stack([c for c, _ in cover])  # (P, K, 4) homogeneous sphere centres
        self._s_r = np.stack([r for _, r in cover])  # (P, K)
        self._table_parts = np.array([p.link not in table_exempt for p in parts])
        self._lowest = _LowestZ(parts)
        self._links = np.array([p.link for p in parts])
        self._T_lp = np.stack([p.T_link_part for p in parts])
        self._lo = np.array([e.lo for e in env]).reshape(-1, 3)
        self._hi = np.array([e.hi for e in env]).reshape(-1, 3)
        clouds = [i for i, e in enumerate(env) if e.cells_lo is not None]
        self._cloud = clouds[0] if clouds else -1
        if clouds:
            self._clo, self._chi = env[self._cloud].cells_lo, env[self._cloud].cells_hi
        self._ulo = self._lo.min(axis=0) if len(env) else np.full(3, np.inf)  # union AABB
        self._uhi = self._hi.max(axis=0) if len(env) else np.full(3, -np.inf)
        # Self-collision of the robot proper: the geometry engineer's checker (its pair list, in C++);
        # here only the parts it does not know (a held object) against links at least 3 away.
        self._robot_self = _robot_self_checker() if self_collision else None
        known = {s.name for s in (*ARM_SHAPES, *HAND_SHAPES)}
        pairs = [(a, b) for a in range(len(parts)) for b in range(a + 1, len(parts))
                 if abs(parts[a].link - parts[b].link) >= 3
                 and not (parts[a].name in known and parts[b].name in known)] if self_collision else []
        self._pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self._req = coal.CollisionRequest()
        self._res = coal.CollisionResult()
        self._tfs = [coal.Transform3s() for _ in parts]
        self._collide = coal.collide

    def check(self, q: np.ndarray) -> CheckResult:
        """The answer for one configuration ``q`` (6,) [rad], every hit named."""
        return self._run(np.asarray(q, dtype=float).reshape(1, 6), stop=False).result

    def check_many(self, Q: np.ndarray, stop: bool = True) -> BatchCheck:
        """Check ``Q`` (N, 6) [rad] coarse to fine, returning at the first colliding configuration
        (``stop=False`` is for a single configuration: every hit reported). On paths of more than 64
        samples every 16th is checked first on its own, so a blocked path costs a fraction of a free one."""
        Q = np.asarray(Q, dtype=float).reshape(-1, 6)
        if not stop or len(Q) <= 64:
            return self._run(Q, stop)
        first = np.arange(0, len(Q), 16)
        res = self._run(Q[first], True)
        if res.collides:
            return res._replace(index=int(first[res.index]))
        rest = np.setdiff1d(np.arange(len(Q)), first)
        res2 = self._run(Q[rest], True)
        n = res.n_checked + res2.n_checked
        return res2._replace(index=int(rest[res2.index]), n_checked=n) if res2.collides else res2._replace(n_checked=n)

    def _set(self, p: int, T: np.ndarray, i: int):
        tf = self._tfs[p]
        tf.setRotation(T[i, p, :3, :3])
        tf.setTranslation(T[i, p, :3, 3])
        return tf

    def _run(self, Q: np.ndarray, stop: bool) -> BatchCheck:
        n = len(Q)
        if n == 0:
            return BatchCheck(False, -1, CheckResult.free(), 0)
        T = link_poses(Q)[:, self._links] @ self._T_lp[None]  # part poses (N, P, 4, 4)
        c = T[..., :3, 3]
        order = check_order(n)
        rank = np.empty(n, dtype=int)
        rank[order] = np.arange(n)
        table = (self._lowest(T) < self.table_z) & self._table_parts  # (N, P) exact
        t_cfg = np.flatnonzero(table.any(axis=1))
        if len(t_cfg) and stop:  # an exact answer: no narrow phase needed
            i = int(t_cfg[np.argmin(rank[t_cfg])])
            hits = [Collision(self.parts[p].name, "table", "table") for p in np.flatnonzero(table[i])]
            return BatchCheck(True, i, CheckResult.of(hits), int(rank[i]) + 1)
        if self._robot_self is not None:
            selfhit = np.flatnonzero(self._robot_self.collides_batch(Q))
            if len(selfhit) and stop:
                i = int(selfhit[np.argmin(rank[selfhit])])
                hits = [h._replace(kind="self") for h in self._robot_self.check(Q[i]).hits]
                return BatchCheck(True, i, CheckResult.of(hits), int(rank[i]) + 1)
        else:
            selfhit = np.zeros(0, dtype=int)
        # broad phase 1: one bounding sphere per part; 2: the part's sphere cover, on the survivors only
        u = np.clip(c, self._ulo, self._uhi) - c  # (N, P, 3): to the union of the AABBs first
        ui, up = np.nonzero(np.einsum("npi,npi->np", u, u) <= self._radii ** 2)
        d = np.clip(c[ui, up][:, None], self._lo[None], self._hi[None]) - c[ui, up][:, None]  # (M, E, 3)
        near = (np.einsum("mei,mei->me", d, d) <= (self._radii[up] ** 2)[:, None]) & self._allowed[up]
        mi, ce = np.nonzero(near)
        ci, cp = ui[mi], up[mi]
        if len(ci) and self._cloud >= 0:  # a cloud candidate must be near an occupied cell
            cl = np.flatnonzero(ce == self._cloud)
            if len(cl):
                x = c[ci[cl], cp[cl]][:, None]
                d = np.clip(x, self._clo[None], self._chi[None]) - x  # (M, C, 3)
                near = (np.einsum("mci,mci->mc", d, d) <= (self._radii[cp[cl]] ** 2)[:, None]).any(axis=1)
                keep = np.ones(len(ci), dtype=bool)
                keep[cl[~near]] = False
                ci, cp, ce = ci[keep], cp[keep], ce[keep]
        if len(ci):
            sc = np.einsum("mij,mkj->mki", T[ci, cp, :3, :], self._s_local[cp])  # (M, k, 3)
            d = np.maximum(self._lo[ce][:, None] - sc, 0) + np.maximum(sc - self._hi[ce][:, None], 0)
            keep = ((d * d).sum(-1) <= self._s_r[cp] ** 2).any(axis=1)
            ci, cp, ce = ci[keep], cp[keep], ce[keep]
        if len(self._pairs):
            a, b = self._pairs[:, 0], self._pairs[:, 1]
            si, sk = np.nonzero(np.linalg.norm(c[:, a] - c[:, b], axis=-1) <= self._radii[a] + self._radii[b])
            if len(si):
                pa, pb = self._pairs[sk, 0], self._pairs[sk, 1]
                ca = np.einsum("mij,mkj->mki", T[si, pa, :3, :], self._s_local[pa])
                cb = np.einsum("mij,mkj->mki", T[si, pb, :3, :], self._s_local[pb])
                dist = np.linalg.norm(ca[:, :, None] - cb[:, None], axis=-1)  # (M, k, k)
                keep = (dist <= self._s_r[pa][:, :, None] + self._s_r[pb][:, None]).any(axis=(1, 2))
                si, sk = si[keep], sk[keep]
        else:
            si = sk = np.zeros(0, dtype=int)
        cfg = np.concatenate([ci, si])
        what = np.concatenate([ce, len(self.env) + sk])  # env index, or len(env) + self-pair index
        part = np.concatenate([cp, self._pairs[sk, 0] if len(sk) else sk])
        by = np.argsort(rank[cfg], kind="stable")
        hit_cfg, hits = -1, []
        for k in by:
            i = int(cfg[k])
            if hit_cfg >= 0 and i != hit_cfg:
                break
            p, w = int(part[k]), int(what[k])
            if w < len(self.env):
                other, name, kind = self.env[w], self.env[w].name, self.env[w].kind
                g, tf = other.geom, other.tf
            else:
                pb = int(self._pairs[w - len(self.env), 1])
                g, tf, name, kind = self.parts[pb].geom, self._set(pb, T, i), self.parts[pb].name, "self"
            self._res.clear()
            self._collide(self.parts[p].geom, self._set(p, T, i), g, tf, self._req, self._res)
            if self._res.isCollision():
                hits.append(Collision(self.parts[p].name, name, kind))
                if stop:
                    hit_cfg = i
        if not stop:  # one configuration (``check``): every hit, the table's and the robot's own too
            hits = [Collision(self.parts[p].name, "table", "table") for p in np.flatnonzero(table[0])] + hits
            if len(selfhit):
                hits += [h._replace(kind="self") for h in self._robot_self.check(Q[0]).hits]
            return BatchCheck(bool(hits), 0 if hits else -1, CheckResult.of(hits), n)
        if hit_cfg >= 0:
            return BatchCheck(True, hit_cfg, CheckResult.of(hits), int(rank[hit_cfg]) + 1)
        return BatchCheck(False, -1, CheckResult.free(), n)


def describe(result: CheckResult) -> str:
    """'free', or the hits as 'part hits other' joined by '; ' (cloud hits without a point count: the
    octree answers occupied or not)."""
    if not result.collides:
        return "free"
    return "; ".join(f"{h.part} hits {h.other}" for h in result.hits)
