"""Collision checking of robot configurations against the scene: the interface the planner uses, and the
implementation on coal primitives (the cloud octree, fitted objects, bin walls, the table plane, self).

The planner only needs ``Checker``: ``check(q) -> CheckResult`` and ``check_many(Q) -> BatchCheck`` (a path's
dense configurations, stopping at the first collision). ``SceneChecker`` runs the numpy broad phase
(``broadphase``) and a coal narrow phase on the surviving pairs only, so configurations far from
everything cost no coal call. Self-collision of the robot proper is ``common.collision.robot_check``'s
(its pair list, batched in C++); it agrees with that checker on whole-robot answers (tested).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple, Protocol

import numpy as np

from common.collision.environment import EnvItem, geometry
from common.collision.results import CheckResult, Collision
from common.robot import ARM_SHAPES, HAND_SHAPES
from services.path.broadphase import Broadphase, Candidates, sphere_cover
from services.path.nearfield import NearGrid
from services.path.robot_parts import Part

__all__ = ["BatchCheck", "Checker", "SceneChecker", "check_order", "describe", "robot_self_checker", "sphere_cover"]


class BatchCheck(NamedTuple):
    """``collides``; ``index`` of the colliding configuration found (-1 if free); its ``result``;
    ``n_checked`` configurations looked at."""

    collides: bool
    index: int
    result: CheckResult
    n_checked: int


class Checker(Protocol):
    def predicate(self):
        """``collides(q) -> bool`` for one configuration, in C++ (pinocchio): the same world, ~10x faster
        a call than ``check_many`` of one state; built on first use (the sampling fallback's)."""
        if self._predicate is None:
            from services.path.pin_checker import pin_predicate

            self._predicate = pin_predicate(*self._pin_args)
        return self._predicate

    def check(self, q: np.ndarray) -> CheckResult: ...

    def check_many(self, Q: np.ndarray) -> BatchCheck: ...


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


@lru_cache(maxsize=512)
def _check_rank(n: int) -> np.ndarray:
    """The position of each sample in ``check_order(n)``."""
    rank = np.empty(n, dtype=int)
    rank[check_order(n)] = np.arange(n)
    rank.setflags(write=False)
    return rank


def describe(result: CheckResult) -> str:
    """'free', or the hits as 'part hits other' joined by '; ' (cloud hits without a point count: the
    octree answers occupied or not)."""
    if not result.collides:
        return "free"
    return "; ".join(f"{h.part} hits {h.other}" for h in result.hits)


@lru_cache(maxsize=256)
def _allowed(parts: tuple[str, ...], env: tuple[str, ...], skip: tuple[tuple[str, str], ...]) -> np.ndarray:
    """(P, E) whether part i is checked against env item j (the pair not in ``skip``); read-only, cached
    by names (a request's checkers repeat them)."""
    skipped = set(skip)
    out = np.array([[(p, e) not in skipped for e in env] for p in parts], dtype=bool).reshape(len(parts), len(env))
    out.setflags(write=False)
    return out


_ROBOT_SHAPES = frozenset(s.name for s in (*ARM_SHAPES, *HAND_SHAPES))  # the robot checker's own parts


_STATIC_POSES: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


@lru_cache(maxsize=64)
def _static_self(q: bytes) -> np.ndarray:
    """The robot's own answers (N,) for the samples of a static leg or line (read-only arrays from
    ``segments.static_leg`` / ``cartesian.static_line``: they repeat from request to request, and these
    answers depend on the configurations alone)."""
    got = robot_self_checker().collides_batch(np.frombuffer(q).reshape(-1, 6))
    got.setflags(write=False)
    return got


@lru_cache(maxsize=1)
def robot_self_checker():
    from common.collision.robot_check import RobotChecker

    return RobotChecker(None, (), table_z_m=None, self_collision=True)


class SceneChecker:
    """``parts`` of the robot against ``env`` items, the table plane z = ``table_z_m`` (parts of links
    ``table_exempt`` excepted: the base stands on it) and, with ``self_collision``, itself (the robot proper
    through ``common.collision.robot_check``; a held object against links at least 3 away), ``skip`` pairs
    (part name, env name) left out; ``grid``: a ``NearGrid`` of (a superset of) ``env``, shared by the
    checkers of one request (built here if None)."""

    takes_links = True  # ``check_many(Q, links=...)``: the samples' link poses, when the caller has them

    def __init__(self, parts: list[Part], env: list[EnvItem], table_z_m: float = 0.0,
                 table_margin_m: float = 0.002, self_collision: bool = True, table_exempt: tuple[int, ...] = (0, 1),
                 skip: tuple[tuple[str, str], ...] = (), grid: NearGrid | None = None):
        import coal

        self.parts, self.env = parts, env
        allowed = _allowed(tuple(p.name for p in parts), tuple(e.name for e in env), tuple(skip))
        self._robot_self = robot_self_checker() if self_collision else None
        known = _ROBOT_SHAPES
        own = [i for i, p in enumerate(parts) if p.name not in known]  # held objects: paired here
        pairs = sorted({(min(a, u), max(a, u)) for u in own for a in range(len(parts))
                        if a != u and abs(parts[a].link - parts[u].link) >= 3}) if self_collision else []
        self._pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        table_parts = np.array([p.link not in table_exempt for p in parts])
        self._bp = Broadphase(parts, env, allowed, self._pairs, table_parts, table_z_m + table_margin_m, grid)
        self._pin_args = (parts, env, allowed, table_z_m + table_margin_m, table_parts, self_collision,
                          {p.name for p in parts if p.name not in known})
        self._predicate = None
        self._req, self._res = coal.CollisionRequest(), coal.CollisionResult()
        self._tfs = None  # one coal transform a part, made on the first exact test
        self._collide = coal.collide

    def predicate(self):
        """``collides(q) -> bool`` for one configuration, in C++ (pinocchio): the same world, ~10x faster
        a call than ``check_many`` of one state; built on first use (the sampling fallback's)."""
        if self._predicate is None:
            from services.path.pin_checker import pin_predicate

            self._predicate = pin_predicate(*self._pin_args)
        return self._predicate

    def check(self, q: np.ndarray) -> CheckResult:
        """The answer for one configuration ``q`` (6,) [rad], every hit named."""
        return self._all_hits(np.asarray(q, dtype=float).reshape(1, 6)).result

    def check_many(self, Q: np.ndarray, stop: bool = True, links: np.ndarray | None = None) -> BatchCheck:
        """Check ``Q`` (N, 6) [rad] coarse to fine, returning at the first colliding configuration
        (``stop=False`` is for a single configuration: every hit reported); ``links``: their link poses
        (N, 8, 4, 4) if already known (``segments.dense_leg``). On paths of more than 64 samples every 16th
        is checked first on its own, so a blocked path costs a fraction of a free one."""
        Q = np.asarray(Q, dtype=float).reshape(-1, 6)
        n = len(Q)
        if n == 0:
            return BatchCheck(False, -1, CheckResult.free(), 0)
        if not stop:
            return self._all_hits(Q, links)
        if n <= 64:
            return self._run(Q, [np.arange(n)], links)
        first = np.arange(0, n, 16)
        rest = np.ones(n, dtype=bool)
        rest[first] = False
        return self._run(Q, [first, np.flatnonzero(rest)], links)

    def _set(self, p: int, T: np.ndarray, i: int):
        if self._tfs is None:
            import coal

            self._tfs = [coal.Transform3s() for _ in self.parts]
        tf = self._tfs[p]
        tf.setRotation(T[i, p, :3, :3])
        tf.setTranslation(T[i, p, :3, 3])
        return tf

    def _narrow(self, cand: Candidates, k: int) -> Collision | None:
        """The exact test of candidate ``k``: the hit, or None."""
        i, p, w = int(cand.cfg[k]), int(cand.part[k]), int(cand.what[k])
        if w < len(self.env):
            item = self.env[w]
            g, tf, name, kind = geometry(item), item.tf, item.name, item.kind
        else:
            pb = int(self._pairs[w - len(self.env), 1])
            g, tf, name, kind = self.parts[pb].geom, self._set(pb, cand.T, i), self.parts[pb].name, "self"
        self._res.clear()
        self._collide(self.parts[p].geom, self._set(p, cand.T, i), g, tf, self._req, self._res)
        return Collision(self.parts[p].name, name, kind) if self._res.isCollision() else None

    def _static_poses(self, qb: bytes, links: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(part poses, table answers) of the static samples ``qb`` (their bytes), cached by value."""
        key = (self._bp.key, self._bp.table_z, self._bp.table_parts.tobytes(), qb)
        got = _STATIC_POSES.get(key)
        if got is None:
            T = self._bp.poses(np.frombuffer(qb).reshape(-1, 6), links)
            got = (T, self._bp.table(T))
            for a in got:
                a.setflags(write=False)
            if len(_STATIC_POSES) >= 32:  # bounded: held objects make new keys
                _STATIC_POSES.clear()
            _STATIC_POSES[key] = got
        return got

    def _run(self, Q: np.ndarray, passes: list[np.ndarray], links: np.ndarray | None = None) -> BatchCheck:
        """The first colliding configuration of ``Q`` (N, 6): ``passes`` (sample indices) one after the other,
        each in its own check order (``check_order``): the table, then the robot itself, then the exact
        tests of the broad phase's candidates, coarse to fine. The poses, the table answers and the coarse
        grid are computed for all samples at once, the robot's own answers a pass at a time."""
        n = len(Q)
        static_self = None
        if Q.flags.writeable:
            T = self._bp.poses(Q, links)
            table = self._bp.table(T)  # (N, P) exact
        else:  # a static leg or line: its poses, table and own answers repeat from request to request
            qb = np.ascontiguousarray(Q).tobytes()
            T, table = self._static_poses(qb, links)
            if self._robot_self is not None:
                static_self = _static_self(qb)
        t_any = table.any(axis=1)
        near = self._bp.near(T)
        done = 0
        rank = np.empty(n, dtype=int)
        for P in passes:
            m = len(P)
            order = P[check_order(m)]
            rank[P] = _check_rank(m)
            t_cfg = P[t_any[P]]
            if len(t_cfg):  # an exact answer: no narrow phase needed
                i = int(t_cfg[np.argmin(rank[t_cfg])])
                hits = [Collision(self.parts[p].name, "table", "table") for p in np.flatnonzero(table[i])]
                return BatchCheck(True, i, CheckResult.of(hits), done + int(rank[i]) + 1)
            s_cfg = P[:0]
            if static_self is not None:
                s_cfg = P[static_self[P]]
            elif self._robot_self is not None:  # per pass: a leg blocked in its first pass skips the rest
                s_cfg = P[self._robot_self.collides_batch(Q if m == n else Q[P])]
            if len(s_cfg):
                i = int(s_cfg[np.argmin(rank[s_cfg])])
                hits = [h._replace(kind="self") for h in self._robot_self.check(Q[i]).hits]
                return BatchCheck(True, i, CheckResult.of(hits), done + int(rank[i]) + 1)
            if near[P].any() or len(self._pairs):
                # coarse to fine: the exact levels for the first samples of the check order, then the rest,
                # so a blocked leg usually stops after an eighth of the work; the first hit in check order
                whole = None if m == n else P
                for cfgs in ([order[:(m + 7) // 8], order[(m + 7) // 8:]] if m >= 32 else [whole]):
                    cand = self._bp.candidates(T, table, near, cfgs)
                    hit_cfg, hits = -1, []
                    for k in np.argsort(rank[cand.cfg], kind="stable"):
                        i = int(cand.cfg[k])
                        if hit_cfg >= 0 and i != hit_cfg:
                            break
                        hit = self._narrow(cand, k)
                        if hit is not None:
                            hits.append(hit)
                            hit_cfg = i
                    if hit_cfg >= 0:
                        return BatchCheck(True, hit_cfg, CheckResult.of(hits), done + int(rank[hit_cfg]) + 1)
            done += m
        return BatchCheck(False, -1, CheckResult.free(), n)

    def _all_hits(self, Q: np.ndarray, links: np.ndarray | None = None) -> BatchCheck:
        """One configuration (``check``): every hit, the table's and the robot's own too."""
        n = len(Q)
        T = self._bp.poses(Q, links)
        table = self._bp.table(T)
        hits = []
        near = self._bp.near(T)
        if near.any() or len(self._pairs):
            cand = self._bp.candidates(T, table, near)
            for k in np.argsort(cand.cfg, kind="stable"):
                hit = self._narrow(cand, k)
                if hit is not None:
                    hits.append(hit)
        hits = [Collision(self.parts[p].name, "table", "table") for p in np.flatnonzero(table[0])] + hits
        if self._robot_self is not None and self._robot_self.collides_batch(Q).any():
            hits += [h._replace(kind="self") for h in self._robot_self.check(Q[0]).hits]
        return BatchCheck(bool(hits), 0 if hits else -1, CheckResult.of(hits), n)
