"""Exact checks against the fitted objects and the bin walls (python-fcl), batched with a sphere cull.

Obstacles are ``common.collision.primitives.Obstacle`` values (``obstacles_from_model``: a primitive
object as itself, a mesh part as its convex pieces, each named by the object id; ``bin_walls``).
Robot shapes (hand boxes, arm capsules) come as fcl geometries with their bounding radii and, per
candidate, their centre frames in base; only pairs where the shape's bounding sphere reaches the obstacle
(an exact point-to-primitive distance in numpy; a lower bound for a convex piece, which drops no pair that
could touch) go to ``fcl.collide``. Lengths [m].
"""

from __future__ import annotations

from typing import NamedTuple

import fcl
import numpy as np

from common.collision.hand_check import HandModel
from common.collision.hand_cloud import distances_to_primitives
from common.collision.hand_cloud import explained as explained_points
from common.collision.primitives import WALL_NAMES, bin_walls, fcl_geometry, obstacles_from_model
from common.messages.sim import BoxSpec
from common.parts import ObjectModel

__all__ = ["FIRST_HIT_NONE", "ObstacleSet", "RobotShapes", "build_obstacles", "cull_pairs", "explained", "first_hits",
           "hand_shapes"]

FIRST_HIT_NONE = -1


class ObstacleSet(NamedTuple):
    """``names`` (M,), ``is_wall`` (M,), fcl ``objects``, and the primitives for the cull: ``kinds``,
    ``sizes``, ``T_base`` (M, 4, 4) and ``pieces`` (M,: a convex one's piece, else None); ``exact`` (M,):
    whether the cull's distance to it is exact (not a convex piece's lower bound)."""

    names: tuple[str, ...]
    is_wall: np.ndarray
    objects: tuple
    kinds: tuple[str, ...]
    sizes: tuple[tuple[float, ...], ...]
    T_base: np.ndarray
    pieces: tuple = ()
    exact: np.ndarray | None = None

    def distances(self, points: np.ndarray, reach_m: float = np.inf) -> np.ndarray:
        """(M, N) [m] of ``points`` (N, 3) from each obstacle (``distances_to_primitives``: exact for the
        primitives, a lower bound for a convex piece; ``reach_m`` as there)."""
        return distances_to_primitives(self.kinds, self.sizes, self.T_base, points, self.pieces or None, reach_m)


class RobotShapes(NamedTuple):
    """Robot primitives: ``names`` (K,), fcl ``geoms`` (K,), bounding ``radii`` (K,) [m]; optionally a
    tighter cover of each by ``S`` spheres: centres ``sub_offsets`` (K, S, 3) in the shape's frame and
    ``sub_radii`` (K,) [m] (None: the bounding sphere alone), and ``sub_inner`` (K,) [m], the radius of a
    ball around each of those centres that lies inside the shape (an obstacle that reaches into it is hit
    for certain, with no fcl call)."""

    names: tuple[str, ...]
    geoms: tuple
    radii: np.ndarray
    sub_offsets: np.ndarray | None = None
    sub_radii: np.ndarray | None = None
    sub_inner: np.ndarray | None = None


def sphere_cover(halves: np.ndarray, n: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` equal spheres along each box's longest axis that cover it: offsets (K, n, 3), radii (K,), and
    the radius (K,) of the ball around each offset that the box contains."""
    halves = np.asarray(halves, dtype=float).reshape(-1, 3)
    K = len(halves)
    axis = halves.argmax(axis=1)
    step = 2 * halves[np.arange(K), axis] / n
    t = (np.arange(n) + 0.5) * step[:, None] - halves[np.arange(K), axis][:, None]  # (K, n)
    offsets = np.zeros((K, n, 3))
    offsets[np.arange(K)[:, None], np.arange(n)[None, :], axis[:, None]] = t
    rest = halves.copy()
    rest[np.arange(K), axis] = step / 2
    return offsets, np.linalg.norm(rest, axis=1), rest.min(axis=1)


def explained(points: np.ndarray, obstacles: ObstacleSet, margin_m: float) -> np.ndarray:
    """Mask (N,) of the points within ``margin_m`` [m] of an obstacle (a fitted object, a bin wall): the
    cloud checks leave them to the exact checks against that obstacle
    (``common.collision.hand_cloud.explained``)."""
    return explained_points(points, obstacles.kinds, obstacles.sizes, obstacles.T_base, margin_m,
                            obstacles.pieces or None)


def build_obstacles(others: list[tuple[str, ObjectModel, np.ndarray]], box: BoxSpec | None, floor_z_m: float,
                    margin_m: float) -> ObstacleSet:
    """The other fitted objects (id, model, T_base_object; a mesh part one obstacle a convex piece) and the
    bin's walls, grown by ``margin_m``."""
    obs = [ob for oid, m, T in others for ob in obstacles_from_model(m, T, oid, margin_m)]
    n_obj = len(obs)
    if box is not None:
        walls = bin_walls((box.center_xy_m[0], box.center_xy_m[1], 0.0), box.inner_size_xy_m[0],
                          box.inner_size_xy_m[1], box.wall_height_m, box.wall_thickness_m, floor_z_m)
        keep = {WALL_NAMES[w] for w in box.walls}
        for w in walls:
            if w.name in keep:
                grown = tuple(s + margin_m for s in w.size)
                obs.append(w._replace(size=grown))
    objects = []
    for ob in obs:
        T = ob.T_base_obstacle
        objects.append(fcl.CollisionObject(fcl_geometry(ob.kind, ob.size, ob.piece),
                                           fcl.Transform(T[:3, :3], T[:3, 3])))
    T_base = np.array([ob.T_base_obstacle for ob in obs]).reshape(-1, 4, 4)
    return ObstacleSet(tuple(ob.name for ob in obs), np.arange(len(obs)) >= n_obj, tuple(objects),
                       tuple(ob.kind for ob in obs), tuple(tuple(ob.size) for ob in obs), T_base,
                       tuple(ob.piece for ob in obs), np.array([ob.kind != "convex" for ob in obs], dtype=bool))


def hand_shapes(hand: HandModel, with_between: bool) -> tuple[RobotShapes, np.ndarray]:
    """The hand's boxes (and optionally the region between the fingers, "between_fingers": another object
    there would be grasped too) as fcl shapes, with their centres (K, 3) in the TCP frame."""
    names, halves, centres = list(hand.names), list(hand.halves), list(hand.centres)
    if with_between:
        names.append("between_fingers")
        halves.append(hand.between_half)
        centres.append(hand.between_centre)
    geoms = tuple(fcl.Box(*(2 * np.asarray(h, dtype=float))) for h in halves)
    radii = np.array([float(np.linalg.norm(h)) for h in halves])
    offsets, sub_r, inner = sphere_cover(np.array(halves))
    return RobotShapes(tuple(names), geoms, radii, offsets, sub_r, inner), np.array(centres)


def cull_pairs(d: np.ndarray, rad: np.ndarray, inner: np.ndarray,
               exact: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """From the distances ``d`` (N, K, M) [m] of each candidate's shapes' cover spheres (radii ``rad``, and
    ``inner`` of the balls the shapes contain, (N, K) each) to each obstacle: the pairs the covers reach,
    ``ii, kk, mm`` sorted by candidate, shape, obstacle; each candidate's first certain hit, ``cut`` (N,), a
    position in them (their count if none); and ``todo``, the positions of the uncertain pairs before it (the
    ones fcl must answer). ``exact`` (M,) or (K, M): False where ``d`` is only a lower bound (a convex
    piece): a pair is then certain only when the cover's centre is inside the obstacle (d = 0: a point of
    the shape in it)."""
    ii, kk, mm = np.nonzero(d <= rad[..., None])
    cut = np.full(len(d), len(ii))
    if len(ii) == 0:
        return ii, kk, mm, cut, ii
    dd = d[ii, kk, mm]
    sure = dd < inner[ii, kk]
    if exact is not None and not exact.all():
        sure &= (exact[mm] if exact.ndim == 1 else exact[kk, mm]) | (dd <= 0.0)
    pos = np.flatnonzero(sure)
    np.minimum.at(cut, ii[pos], pos)
    return ii, kk, mm, cut, np.flatnonzero(~sure & (np.arange(len(ii)) < cut[ii]))


def first_hits(T_shapes: np.ndarray, shapes: RobotShapes, obstacles: ObstacleSet) -> tuple[np.ndarray, np.ndarray]:
    """For candidates whose shapes sit at ``T_shapes`` (N, K, 4, 4) in base: the first obstacle hit and the
    shape that hit it, (N,) each, ``FIRST_HIT_NONE`` where free. "First" is in (shape, obstacle) order.

    Pairs whose covering spheres miss the obstacle are free; pairs where an obstacle reaches into a ball
    the shape contains (``sub_inner``) are hit; only the rest go to ``fcl.collide``, and only up to each
    candidate's first certain hit."""
    n = len(T_shapes)
    hit_ob = np.full(n, FIRST_HIT_NONE)
    hit_sh = np.full(n, FIRST_HIT_NONE)
    if n == 0 or not obstacles.names:
        return hit_ob, hit_sh
    p = T_shapes[:, :, :3, 3]  # (N, K, 3)
    # cull: the distance from the shape's covering spheres to each obstacle, exact for its primitive
    if shapes.sub_offsets is not None:
        S = shapes.sub_offsets.shape[1]
        R = T_shapes[:, :, :3, :3]
        q = p[:, :, None, :] + np.matmul(R[:, :, None], shapes.sub_offsets[None, :, :, :, None])[..., 0]
        rad = shapes.sub_radii
        inner = shapes.sub_inner if shapes.sub_inner is not None else np.zeros(len(rad))
    else:
        S, q, rad, inner = 1, p[:, :, None, :], shapes.radii, np.zeros(len(shapes.radii))
    d = obstacles.distances(q.reshape(-1, 3), float(np.max(rad)))
    d = d.reshape(len(obstacles.names), n, -1, S).min(axis=3).transpose(1, 2, 0)  # (N, K, M)
    ii, kk, mm, cut, todo = cull_pairs(d, np.broadcast_to(rad, d.shape[:2]), np.broadcast_to(inner, d.shape[:2]),
                                       obstacles.exact)
    if len(ii) == 0:
        return hit_ob, hit_sh
    movers = [fcl.CollisionObject(g, fcl.Transform()) for g in shapes.geoms]
    req = fcl.CollisionRequest()
    for i, k, m in zip(ii[todo].tolist(), kk[todo].tolist(), mm[todo].tolist(), strict=True):
        if hit_ob[i] != FIRST_HIT_NONE:
            continue
        T = T_shapes[i, k]
        movers[k].setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
        if fcl.collide(movers[k], obstacles.objects[m], req, fcl.CollisionResult()):
            hit_ob[i], hit_sh[i] = m, k
    rest = np.flatnonzero((hit_ob == FIRST_HIT_NONE) & (cut < len(ii)))
    hit_ob[rest], hit_sh[rest] = mm[cut[rest]], kk[cut[rest]]
    return hit_ob, hit_sh
