"""The hand vs the fitted objects and the bin walls (exact, python-fcl), for a chunk of candidates in one go.

Four checks per candidate, in this order (the first that hits rejects it): the hand at the grasp with the
region between its fingers vs the other objects and the walls (another object there would be grasped too),
the hand (its parts only) vs the target itself, then both along the swept approach. They answer as
``obstacles.first_hits`` called per opening and per check on the survivors of the previous one would, in
one sphere cull over (candidate, check, shape, obstacle) pairs: the first hit in (check, shape, obstacle)
order is the first check's first hit. The shapes go in three groups, each for the candidates the groups
before left free: the palm at the grasp (it decides most), the rest of the first check, the other checks.
Lengths [m].
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import fcl
import numpy as np

from services.grasp.checks import hand_at, swept_hand
from services.grasp.obstacles import FIRST_HIT_NONE, ObstacleSet, cull_pairs, hand_shapes

__all__ = ["PASSES", "HandHits", "hand_obstacle_hits"]

# (swept, against the target, with the region between the fingers), in check order
PASSES = ((False, False, True), (False, True, False), (True, False, False), (True, True, False))


class HandHits(NamedTuple):
    """Per candidate: the check (index into ``PASSES``), the obstacle (in its set: the others and the walls,
    or the target's) and the shape name that hit first; check -1 where free."""

    check: np.ndarray
    obstacle: np.ndarray
    shape: list[str]


@lru_cache(maxsize=256)
def _hand_shapes(opening_m: float, include_lrf: bool, swept_m: float, with_between: bool):
    """The fcl shapes of the hand at an opening, swept ``swept_m`` along its approach (built once)."""
    return hand_shapes(swept_hand(hand_at(opening_m, include_lrf, 0.0), swept_m), with_between=with_between)


class _Packed(NamedTuple):
    """The shapes of the four checks side by side (K' in all) at each of the openings (O,): centres
    (O, K', 3) in the TCP frame, the axis (O, K') of each shape its cover spheres lie on and their offsets
    along it (O, K', S), the spheres' radii and inner radii (O, K'), fcl geometries [O][K']; per shape
    (K',) its check, name and set (0 the others and the walls, 1 the target); the groups of columns
    checked in turn."""

    centres: np.ndarray
    axis: np.ndarray
    along: np.ndarray
    radii: np.ndarray
    inner: np.ndarray
    geoms: tuple
    check: np.ndarray
    names: tuple[str, ...]
    target: tuple[int, ...]
    groups: tuple[np.ndarray, ...]


@lru_cache(maxsize=256)
def _packed(openings: tuple[float, ...], include_lrf: bool, pre_m: float) -> _Packed:
    cen, off, rad, inner, geoms = [], [], [], [], []
    check, names, columns = None, None, None
    for op in openings:
        parts = [_hand_shapes(op, include_lrf, pre_m if swept else 0.0, between) for swept, _, between in PASSES]
        cen.append(np.concatenate([c for _, c in parts]))
        off.append(np.concatenate([s.sub_offsets for s, _ in parts]))
        rad.append(np.concatenate([s.sub_radii for s, _ in parts]))
        inner.append(np.concatenate([s.sub_inner for s, _ in parts]))
        geoms.append(tuple(g for s, _ in parts for g in s.geoms))
        if check is None:
            check = np.concatenate([np.full(len(c), p) for p, (_, c) in enumerate(parts)])
            names = tuple(n for s, _ in parts for n in s.names)
            first = np.flatnonzero(check == 0)
            # the palm alone (it decides most candidates), the rest of the first check, the other checks
            columns = (first[:1], first[1:], np.flatnonzero(check > 0))
    off = np.array(off)  # (O, K', S, 3), along one axis of each shape (``obstacles.sphere_cover``)
    axis = np.abs(off).sum(axis=2).argmax(axis=2)  # (O, K')
    along = np.take_along_axis(off, axis[:, :, None, None], axis=3)[..., 0]
    back = np.zeros_like(off)
    np.put_along_axis(back, axis[:, :, None, None], along[..., None], axis=3)
    if not np.array_equal(back, off):
        raise ValueError("hand_obstacles: a shape's cover spheres are not on one of its axes")
    return _Packed(np.array(cen), axis, along, np.array(rad), np.array(inner),
                   tuple(geoms), check, names, tuple(int(PASSES[c][1]) for c in check),
                   tuple(g for g in columns if len(g)))


def hand_obstacle_hits(T: np.ndarray, opening: np.ndarray, obstacles: ObstacleSet, target: ObstacleSet,
                       include_lrf: bool, pre_m: float) -> HandHits:
    """The first hit (see the module doc) of the hand at poses ``T`` (N, 4, 4) and openings (N,) [m]."""
    n = len(T)
    hit_p = np.full(n, FIRST_HIT_NONE)
    hit_ob = np.full(n, FIRST_HIT_NONE)
    hit_k = np.full(n, FIRST_HIT_NONE)
    if n == 0:
        return HandHits(hit_p, hit_ob, [])
    ops, which = np.unique(opening, return_inverse=True)
    pk = _packed(tuple(float(o) for o in ops), include_lrf, float(pre_m))
    sets = (obstacles, target)
    M = max(len(s.names) for s in sets)
    req = fcl.CollisionRequest()
    movers: dict[tuple[int, int], fcl.CollisionObject] = {}
    alive = np.arange(n)
    for cols in pk.groups:  # the columns in order, a group at a time, for the candidates not yet hit
        if len(alive) == 0:
            break
        na, w = len(alive), which[alive]
        R = T[alive, :3, :3]
        c = pk.centres[w][:, cols]
        # the shape centres (na, Kg, 3): R c summed as numpy's einsum sums it (the same bits as
        # ``first_hits``'s callers); the cover spheres (na, Kg, S, 3) lie on one axis of their shape
        p = T[alive, None, :3, 3] + ((R[:, None, :, 0] * c[:, :, 0, None] + R[:, None, :, 2] * c[:, :, 2, None])
                                     + R[:, None, :, 1] * c[:, :, 1, None])
        axis = R.transpose(0, 2, 1)[np.arange(na)[:, None], pk.axis[w][:, cols]]  # (na, Kg, 3)
        q = p[:, :, None, :] + axis[:, :, None, :] * pk.along[w][:, cols, :, None]
        S = q.shape[2]
        d = np.full((na, len(cols), M), np.inf)
        reach = float(pk.radii[w][:, cols].max())  # the covers' reach: convex pieces' bounds only within it
        for si, obs in enumerate(sets):
            sub = np.flatnonzero(np.asarray(pk.target)[cols] == si)
            if not obs.names or len(sub) == 0:
                continue
            dd = obs.distances(q[:, sub].reshape(-1, 3), reach)
            d[:, sub, :len(obs.names)] = dd.reshape(len(obs.names), na, len(sub), S).min(axis=3).transpose(1, 2, 0)
        exact = np.ones((len(cols), M), dtype=bool)  # (shape, obstacle): a convex piece's distance is a bound
        for si, obs in enumerate(sets):
            if obs.exact is not None and len(obs.names):
                exact[np.asarray(pk.target)[cols] == si, :len(obs.names)] = obs.exact
        ii, kk, mm, cut, todo = cull_pairs(d, pk.radii[w][:, cols], pk.inner[w][:, cols], exact)
        if len(ii) == 0:
            continue
        got = np.zeros(na, dtype=bool)
        done, placed = set(), None
        wl, cl = w.tolist(), cols.tolist()
        for i, k, m in zip(ii[todo].tolist(), kk[todo].tolist(), mm[todo].tolist(), strict=True):
            if i in done:
                continue
            if placed != (i, k):  # the shape's mover, at this candidate (pairs of one shape come in a row)
                key = (wl[i], cl[k])
                mv = movers.get(key)
                if mv is None:
                    mv = movers[key] = fcl.CollisionObject(pk.geoms[key[0]][key[1]], fcl.Transform())
                mv.setTransform(fcl.Transform(R[i], p[i, k]))
                objects = sets[pk.target[key[1]]].objects
                placed = (i, k)
            if fcl.collide(mv, objects[m], req, fcl.CollisionResult()):
                done.add(i)
                hit_ob[alive[i]], hit_k[alive[i]] = m, cl[k]
        got[list(done)] = True
        rest = np.flatnonzero(~got & (cut < len(ii)))
        hit_ob[alive[rest]], hit_k[alive[rest]] = mm[cut[rest]], cols[kk[cut[rest]]]
        got[rest] = True
        alive = alive[~got]
    got = hit_k != FIRST_HIT_NONE
    hit_p[got] = pk.check[hit_k[got]]
    return HandHits(hit_p, hit_ob, [pk.names[k] if k >= 0 else "" for k in hit_k.tolist()])
