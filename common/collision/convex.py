"""A part's convex pieces (``common.parts.ConvexPiece``, from its convex decomposition) as collision geometry:
clean hulls, grown or shrunk by a margin, centred on their bounding box, as coal and python-fcl convex
geometry, and point distances for the culls and the "explained" masks.

Growing: the Minkowski sum of a piece with a ball of radius m is not a polytope; the piece grown here is the
intersection of its face planes pushed out by m and of its supporting planes in 26 directions (the axes, the
face and the corner diagonals) pushed out by m. Every one of those half-spaces holds the Minkowski sum, so the
grown piece holds it too (conservative); it is exact across the faces, and the 26 caps keep an acute corner
from growing a long spike (a plane offset alone moves a corner of angle a by m / sin(a / 2)). Shrinking by s is
exact for a convex piece (its planes pulled in by s), stopped where the piece would get thinner than a floor.
The half-space intersection and the hulls are scipy's (Qhull).

Distances: ``distance_bound`` is max over the faces of (n . p - d), at least 0: exact across a face and
inside (0), short of the true distance near an edge or a corner, so it is a lower bound everywhere. A cull
that drops a pair only when the bound exceeds its reach drops no pair that could touch (safe); a "certain hit"
needs an upper bound instead, which the bound is only inside (0). ``distance`` is exact (the bound's inside
test, then the distance to the piece's triangles, open3d) for what must not be over-counted: the points
left out of a cloud check because an obstacle explains them. Lengths [m], model or piece frame as named.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.errors import GeometryError
from common.parts import ConvexPiece

__all__ = ["CAP_DIRECTIONS", "MIN_INRADIUS_M", "Centred", "centred_piece", "coal_convex", "distance", "distance_bound",
           "fcl_convex", "grown_piece", "hull_piece", "inradius", "shrink_depth"]

MIN_INRADIUS_M = 1e-3
"""A shrunk piece keeps at least an inscribed ball of this radius [m] (a primitive: at least this half size)."""

_DIRS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)],
                 dtype=float)
CAP_DIRECTIONS = _DIRS / np.linalg.norm(_DIRS, axis=1, keepdims=True)
"""The 26 unit directions of the supporting planes that cap a grown piece's corners."""

_CACHE_SIZE = 4096


class _IdCache:
    """Values computed from a piece, keyed by the piece's identity (a ``ConvexPiece`` holds arrays: no hash);
    each entry keeps its piece alive, so an id is never reused while cached. Bounded: cleared when full."""

    def __init__(self):
        self._d: dict[tuple, tuple[ConvexPiece, object]] = {}

    def get(self, piece: ConvexPiece, extra: tuple, make):
        key = (id(piece), *extra)
        got = self._d.get(key)
        if got is not None and got[0] is piece:
            return got[1]
        value = make()
        if len(self._d) >= _CACHE_SIZE:
            self._d.clear()
        self._d[key] = (piece, value)
        return value


_GROWN, _CENTRED, _COAL, _FCL, _SCENE, _PLANES, _INSCRIBED = (_IdCache() for _ in range(7))


def hull_piece(points: np.ndarray) -> ConvexPiece:
    """The convex hull of ``points`` (N, 3) as a piece: unique vertices, triangles turned outward (Qhull's
    facets carry no orientation), planes from them. ``GeometryError`` for fewer than 4 points or a flat set."""
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) < 4:
        raise GeometryError(f"a convex piece needs at least 4 points, got {len(p)}")
    try:
        hull = ConvexHull(p)
    except QhullError as exc:
        raise GeometryError(f"a convex piece of {len(p)} points is flat or degenerate: "
                            f"{str(exc).splitlines()[0]}") from None
    used = hull.vertices
    remap = np.full(len(p), -1)
    remap[used] = np.arange(len(used))
    faces = remap[hull.simplices]
    v = p[used]
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) > 0
    faces = np.where(outward[:, None], faces, faces[:, ::-1])
    return ConvexPiece.from_hull(v, faces)


def _unique_planes(planes: np.ndarray) -> np.ndarray:
    """The distinct planes of a piece (coplanar triangles give the same plane several times)."""
    _, idx = np.unique(np.round(planes, 9), axis=0, return_index=True)
    return planes[np.sort(idx)]


def _inscribed(planes: np.ndarray) -> tuple[np.ndarray, float]:
    """The centre and radius [m] of the largest ball inside {n . x <= d} (the Chebyshev centre, a linear
    programme: maximise r subject to n . x + r <= d)."""
    from scipy.optimize import linprog

    A = np.column_stack([planes[:, :3], np.ones(len(planes))])
    res = linprog(np.array([0.0, 0.0, 0.0, -1.0]), A_ub=A, b_ub=planes[:, 3],
                  bounds=[(None, None)] * 3 + [(0.0, None)], method="highs")
    if not res.success:
        raise GeometryError(f"a convex piece has no interior ({res.message})")
    return res.x[:3], float(res.x[3])


def _intersect(halfspaces: np.ndarray, inside: np.ndarray) -> ConvexPiece:
    """The polytope {x : A x <= b} (``halfspaces`` rows (a, b)) around the interior point ``inside``."""
    from scipy.spatial import HalfspaceIntersection

    hs = HalfspaceIntersection(np.column_stack([halfspaces[:, :3], -halfspaces[:, 3]]), inside)
    return hull_piece(hs.intersections)


def inradius(piece: ConvexPiece) -> float:
    """The radius [m] of the largest ball inside the piece (cached by identity)."""
    return _INSCRIBED.get(piece, (), lambda: _inscribed(_unique_planes(piece.planes)))[1]


def shrink_depth(piece: ConvexPiece, shrink_m: float, min_inradius_m: float = MIN_INRADIUS_M) -> float:
    """How far [m] ``grown_piece(piece, -shrink_m)`` pulls the piece in: ``shrink_m``, or less for a piece
    too thin to keep an inscribed ball of ``min_inradius_m`` (0 for one already thinner)."""
    return max(0.0, min(float(shrink_m), inradius(piece) - min_inradius_m))


def grown_piece(piece: ConvexPiece, margin_m: float, min_inradius_m: float = MIN_INRADIUS_M) -> ConvexPiece:
    """``piece`` grown by ``margin_m`` [m] > 0 (a conservative cover of its Minkowski sum with a ball, see the
    module doc) or shrunk by -``margin_m`` < 0 (exact, but never below an inscribed ball of
    ``min_inradius_m``: ``shrink_depth``); 0: the piece's clean hull. Cached per piece (by identity) and
    margin."""
    m = float(margin_m)

    def make() -> ConvexPiece:
        base = hull_piece(piece.vertices)
        if m == 0.0:
            return base
        planes = _unique_planes(base.planes)
        centre, _ = _inscribed(planes)
        if m > 0:
            caps = np.column_stack([CAP_DIRECTIONS, (base.vertices @ CAP_DIRECTIONS.T).max(axis=0)])
            return _intersect(np.vstack([planes, caps]) + np.array([0.0, 0.0, 0.0, m]), centre)
        s = shrink_depth(piece, -m, min_inradius_m)
        if s <= 0:
            return base
        return _intersect(planes - np.array([0.0, 0.0, 0.0, s]), centre)

    return _GROWN.get(piece, (m, float(min_inradius_m)), make)


class Centred(NamedTuple):
    """A piece moved to its bounding box's centre: ``centre`` (3,) [m] in the piece's frame, ``half`` (3,)
    its bounding box's half extents [m], ``piece`` the piece in the centred frame (p - centre)."""

    centre: np.ndarray
    half: np.ndarray
    piece: ConvexPiece


def centred_piece(piece: ConvexPiece) -> Centred:
    """``piece`` about the centre of its bounding box (cached by identity): a frame where its box, and so
    every box-based bound of the checkers (AABBs, sphere covers), is centred and symmetric."""

    def make() -> Centred:
        lo, hi = piece.vertices.min(axis=0), piece.vertices.max(axis=0)
        c = (lo + hi) / 2
        planes = piece.planes.copy()
        planes[:, 3] -= planes[:, :3] @ c
        return Centred(c, np.maximum((hi - lo) / 2, 1e-6), ConvexPiece(piece.vertices - c, piece.faces, planes))

    return _CENTRED.get(piece, (), make)


def coal_convex(piece: ConvexPiece):
    """The piece as a ``coal.Convex`` (its vertices and triangles; cached by identity)."""

    def make():
        import coal

        pts = coal.StdVec_Vec3s()
        for v in piece.vertices:
            pts.append(np.asarray(v, dtype=float))
        tris = coal.StdVec_Triangle()
        for a, b, c in piece.faces.tolist():
            tris.append(coal.Triangle(a, b, c))
        return coal.Convex(pts, tris)

    return _COAL.get(piece, (), make)


def fcl_convex(piece: ConvexPiece):
    """The piece as a python-fcl ``Convex`` (cached by identity)."""

    def make():
        import fcl

        faces = np.column_stack([np.full(len(piece.faces), 3), piece.faces]).astype(np.int32).ravel()
        return fcl.Convex(np.asarray(piece.vertices, dtype=float), len(piece.faces), faces)

    return _FCL.get(piece, (), make)


def distance_bound(piece: ConvexPiece, local: np.ndarray) -> np.ndarray:
    """A lower bound (N,) [m] on the distance of points ``local`` (N, 3, the piece's frame) from the piece:
    0 inside, exact across a face, short near an edge or a corner (see the module doc). Its distinct planes
    only (coplanar triangles share one; cached)."""
    planes = _PLANES.get(piece, (), lambda: _unique_planes(piece.planes))
    p = np.asarray(local, dtype=float).reshape(-1, 3)
    return np.maximum((p @ planes[:, :3].T - planes[:, 3]).max(axis=1), 0.0)


def _scene(piece: ConvexPiece):
    def make():
        import open3d as o3d

        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(piece.vertices.astype(np.float32)),
                            o3d.core.Tensor(piece.faces.astype(np.uint32)))
        return scene

    return _SCENE.get(piece, (), make)


def distance(piece: ConvexPiece, local: np.ndarray) -> np.ndarray:
    """The exact distance (N,) [m] of points ``local`` (N, 3, the piece's frame) from the solid piece: 0
    inside (its planes), else the distance to its triangles (open3d, float32: ~1e-8 m at these sizes)."""
    p = np.asarray(local, dtype=float).reshape(-1, 3)
    out = distance_bound(piece, p)
    out_idx = np.flatnonzero(out > 0)
    if len(out_idx):
        import open3d as o3d

        q = o3d.core.Tensor(p[out_idx].astype(np.float32))
        # never below the bound (float32 rounding of a point just off a face)
        out[out_idx] = np.maximum(_scene(piece).compute_distance(q).numpy().astype(float), out[out_idx])
    return out
