"""Hypothesis verification: explained points, Eq. 2 support, and free space.

Free space: every measured point p was seen along the ray from its sensor origin o; the segment (o, p) is
empty space. A pose whose solid would intersect such a segment (deeper than a margin, and short of p by the
margin) is contradicted: the sensor saw through it. Tested by sampling the segments that pass through the
model's bounding sphere and evaluating the model's signed distance there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.parts import CylinderModel, SquarePillarModel
from services.recognition.icp import ModelCloud
from services.recognition.nn import Index, row_norms
from services.recognition.sdf_grid import sdf_grid
from services.recognition.visibility import visible_mask

__all__ = ["Evidence", "coverage_radius", "deep_inside", "deep_inside_along_z", "evaluate",
           "explained_mask", "ray_set", "see_through_rays", "surface_distance_normal"]


@dataclass(frozen=True)
class Evidence:
    """``explained``: indices of the search points explained; ``support``: share of Eq. 2 model points with
    a measured point within ``cover_m`` (the inlier distance, or more where the measured points are sparser,
    ``coverage_radius``); ``see_through``: violating rays / (violating + explained);
    ``score``: sum over explained points of (1 - (d / inlier_dist)^2), so tighter fits of the same points win,
    minus the number of measured points the solid would hide (inside it deeper than the inlier distance:
    the sensor cannot have seen them); ``n_inside``: that number."""

    explained: np.ndarray
    support: float
    see_through: float
    n_visible: int
    score: float = 0.0
    n_inside: int = 0
    cover_m: float = 0.0

    @property
    def n_explained(self) -> int:
        return len(self.explained)


def _lateral_and_half_length(model) -> tuple[float | tuple[float, float], float] | None:
    """(radius, half-length) of a cylinder, ((half x, half y), half-length) of a box-shaped pillar, else None."""
    if type(model) is CylinderModel:
        return model.radius_m, model.length_m / 2
    if type(model) is SquarePillarModel:
        hx, hy, hz = (float(h) for h in np.asarray(model.half_extents_m))
        return (hx, hy), hz
    return None


def _lateral_inside(shape, p: np.ndarray, depth_m: float) -> np.ndarray:
    lat = shape[0]
    if isinstance(lat, tuple):
        return (np.abs(p[:, 0]) - lat[0] < -depth_m) & (np.abs(p[:, 1]) - lat[1] < -depth_m)
    return np.hypot(p[:, 0], p[:, 1]) - lat < -depth_m


def surface_distance_normal(model, p: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact distance (...) [m] from points ``p`` (..., 3) (model frame) to a cylinder's or a box-shaped
    pillar's surface, and the outward unit normal (..., 3) of the surface there (outside an edge or a rim:
    the direction from the nearest surface point; inside: the nearest face's, the first of ties); None for
    other shapes. Unlike the normal of the nearest sample of a model cloud, it does not jump as the samples
    slide past a point."""
    shape = _lateral_and_half_length(model)
    if shape is None:
        return None
    p = np.asarray(p, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    lat, half = shape
    sz = np.where(z < 0, -1.0, 1.0)
    dz = np.abs(z) - half
    if isinstance(lat, tuple):  # box: per-axis excess; inside, the face of the largest (the first of ties)
        sx, sy = np.where(x < 0, -1.0, 1.0), np.where(y < 0, -1.0, 1.0)
        dx, dy = np.abs(x) - lat[0], np.abs(y) - lat[1]
        outward = np.stack([np.maximum(dx, 0.0) * sx, np.maximum(dy, 0.0) * sy, np.maximum(dz, 0.0) * sz], -1)
        on_x = (dx >= dy) & (dx >= dz)
        on_y = ~on_x & (dy >= dz)
        face_normal = np.stack([np.where(on_x, sx, 0.0), np.where(on_y, sy, 0.0),
                                np.where(~on_x & ~on_y, sz, 0.0)], -1)
        excess = np.where(on_x, dx, np.where(on_y, dy, dz))
    else:  # cylinder: radial and axial excess
        r = np.hypot(x, y)
        off_axis = r > 1e-12
        safe_r = np.where(off_axis, r, 1.0)
        ux, uy = np.where(off_axis, x / safe_r, 1.0), np.where(off_axis, y / safe_r, 0.0)
        dr = r - lat
        outward = np.stack([np.maximum(dr, 0.0) * ux, np.maximum(dr, 0.0) * uy, np.maximum(dz, 0.0) * sz], -1)
        radial = dr > dz
        face_normal = np.stack([np.where(radial, ux, 0.0), np.where(radial, uy, 0.0),
                                np.where(radial, 0.0, sz)], -1)
        excess = np.maximum(dr, dz)
    outside_len = np.linalg.norm(outward, axis=-1)
    outside = excess > 0
    dist = np.where(outside, outside_len, -excess)
    normal = np.where(outside[..., None], outward / np.where(outside_len > 0, outside_len, 1.0)[..., None],
                      face_normal)
    return dist, normal


def deep_inside(model, p: np.ndarray, depth_m: float = 0.0) -> np.ndarray:
    """``model.signed_distance(p) < -depth_m`` (model frame; depth >= 0) without the distance itself: for a
    cylinder or a box the signed distance is below -depth exactly when every one of its per-axis terms is (any
    positive term makes it positive); a part of any other shape (a user's mesh) by its signed distance
    sampled on a grid once (``sdf_grid``: an open3d signed distance per pose was a third of a mesh pile's
    recognition time, its convex pieces one by one a third of a T-pipe pile's)."""
    shape = _lateral_and_half_length(model)
    if shape is None and depth_m >= 0:
        return sdf_grid(model).inside(p, depth_m)
    if shape is None or depth_m < 0:
        return model.signed_distance(p) < -depth_m
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    return _lateral_inside(shape, p, depth_m) & (np.abs(p[:, 2]) - shape[1] < -depth_m)


def deep_inside_along_z(model, p: np.ndarray, shifts: np.ndarray, depth_m: float = 0.0) -> np.ndarray:
    """(S, P): ``deep_inside`` of the points ``p`` moved by ``-shift`` along z, for each shift (the lateral
    terms are the same for every shift: computed once)."""
    shape = _lateral_and_half_length(model)
    if shape is None or depth_m < 0:
        q = (p[None, :, :] - shifts[:, None, None] * np.array([0.0, 0.0, 1.0])).reshape(-1, 3)
        return deep_inside(model, q, depth_m).reshape(len(shifts), -1)
    z = p[None, :, 2] - shifts[:, None] * 1.0
    return _lateral_inside(shape, p, depth_m)[None, :] & (np.abs(z) - shape[1] < -depth_m)


def explained_mask(mc: ModelCloud, T: np.ndarray, points: np.ndarray, normals: np.ndarray | None,
                   inlier_dist_m: float, max_angle_deg: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (P,): the point is within ``inlier_dist_m`` of the model surface (and, given normals, its
    normal within ``max_angle_deg`` of the model's); and the distances (P,) [m]."""
    pm = (points - T[:3, 3]) @ T[:3, :3]
    idx, d = mc.index.nearest(pm)
    ok = d < inlier_dist_m  # outside the grid: d = inf
    if normals is not None and len(points):
        nm = normals @ T[:3, :3]
        ok &= np.einsum("ij,ij->i", nm, mc.normals[idx]) > np.cos(np.radians(max_angle_deg))
    return ok, d


def _chord_interval(model, O: np.ndarray, U: np.ndarray, margin_m: float):
    """Exact (t0, t1) of each ray O + t U (model frame) inside the solid shrunk by ``margin_m`` (empty:
    t1 <= t0), for cylinders and boxes; None for other shapes (sampled instead)."""
    if isinstance(model, CylinderModel):
        r, half = model.radius_m - margin_m, np.array([np.inf, np.inf, model.length_m / 2 - margin_m])
    elif isinstance(model, SquarePillarModel):
        r, half = None, np.asarray(model.half_extents_m, float) - margin_m
    else:
        return None
    if (r is not None and r <= 0) or (half <= 0).any():
        z = np.zeros(len(O))
        return z, z
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (-half - O) / U, (half - O) / U  # slabs (inf / nan where parallel: handled below)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    par = U == 0
    inside = np.abs(O) < half
    lo = np.where(par, np.where(inside, -np.inf, np.inf), lo)
    hi = np.where(par, np.where(inside, np.inf, -np.inf), hi)
    t0, t1 = lo.max(axis=1), hi.min(axis=1)
    if r is not None:  # the side: |O_xy + t U_xy| < r
        qa = U[:, 0] ** 2 + U[:, 1] ** 2
        qb = O[:, 0] * U[:, 0] + O[:, 1] * U[:, 1]
        qc = O[:, 0] ** 2 + O[:, 1] ** 2 - r * r
        disc = qb * qb - qa * qc
        ok = (disc > 0) & (qa > 1e-18)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        qa_ = np.where(ok, qa, 1.0)
        c0 = np.where(ok, (-qb - sq) / qa_, np.where((qa <= 1e-18) & (qc < 0), -np.inf, np.inf))
        c1 = np.where(ok, (-qb + sq) / qa_, np.where((qa <= 1e-18) & (qc < 0), np.inf, -np.inf))
        t0, t1 = np.maximum(t0, c0), np.minimum(t1, c1)
    return t0, t1


def _piece_interval(planes: np.ndarray, O: np.ndarray, U: np.ndarray, margin_m: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(t0, t1) of each ray O + t U inside the convex piece {x : n . x <= d - margin} (empty: t1 <= t0)."""
    n, d = planes[:, :3], planes[:, 3] - margin_m
    num = d[None, :] - O @ n.T  # (R, F): the ray's slack at t = 0
    den = U @ n.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    entering, leaving = den < -1e-12, den > 1e-12
    t0 = np.where(entering, t, -np.inf).max(axis=1)
    t1 = np.where(leaving, t, np.inf).min(axis=1)
    parallel_out = ((np.abs(den) <= 1e-12) & (num < 0)).any(axis=1)  # parallel to a face, outside it
    return t0, np.where(parallel_out, -np.inf, t1)


def ray_set(points: np.ndarray, origins: np.ndarray) -> tuple[np.ndarray, ...]:
    """(points, origins, unit directions, lengths [m]) of the rays origin -> point: the free-space evidence
    of ``evaluate``, with what every pose's test needs computed once."""
    d = points - origins
    L = row_norms(d)
    return points, origins, d / np.maximum(L, 1e-12)[:, None], L


def see_through_rays(model, T: np.ndarray, points: np.ndarray, origins: np.ndarray, margin_m: float,
                     step_m: float = 0.004, unit: tuple[np.ndarray, np.ndarray] | None = None) -> int:
    """Number of rays (origin -> point) that cross the solid deeper than ``margin_m`` before their end
    (exactly for cylinders and boxes; other shapes by samples every ``step_m``). ``unit``: the rays' unit
    directions and lengths, when known (``ray_set``)."""
    c, R = T[:3, 3], model.bounding_radius_m
    if unit is None:
        unit = ray_set(points, origins)[2:]
    u, L = unit
    tc = np.einsum("ij,ij->i", c - origins, u)
    miss2 = np.einsum("ij,ij->i", c - origins, c - origins) - tc**2
    hit = miss2 < R * R
    if not hit.any():
        return 0
    half = np.sqrt(np.maximum(R * R - miss2[hit], 0))
    t0 = np.maximum(tc[hit] - half, 0)
    t1 = np.minimum(tc[hit] + half, L[hit] - margin_m)
    O, U = (origins[hit] - c) @ T[:3, :3], u[hit] @ T[:3, :3]
    exact = _chord_interval(model, O, U, margin_m)
    if exact is not None:
        return int((np.minimum(t1, exact[1]) > np.maximum(t0, exact[0])).sum())
    if model.convex_pieces:  # each piece shrunk by the margin, clipped exactly (Cyrus-Beck)
        # only the rays through a piece's bounding sphere and not yet known to cross are clipped to it: the
        # 32-piece T-pipe's pieces each see a few of the rays through the part's sphere (22 -> 12 ms a pose
        # of 1,700 rays)
        crosses = np.zeros(len(O), dtype=bool)
        for piece in model.convex_pieces:
            centre = piece.vertices.mean(axis=0)
            r2 = float(((piece.vertices - centre) ** 2).sum(axis=1).max())
            w = O - centre
            along = np.einsum("ij,ij->i", w, U)
            sel = np.flatnonzero(~crosses & (np.einsum("ij,ij->i", w, w) - along**2 < r2))
            if len(sel):
                a, b = _piece_interval(piece.planes, O[sel], U[sel], margin_m)
                crosses[sel] = np.minimum(t1[sel], b) > np.maximum(t0[sel], a)
        return int(crosses.sum())
    n_s = int(np.ceil(2 * R / step_m)) + 1
    f = np.linspace(0, 1, n_s)
    ts = t0[:, None] + (t1 - t0)[:, None] * f[None, :]
    valid = t1 > t0
    samples = origins[hit][:, None, :] + ts[:, :, None] * u[hit][:, None, :]
    sd = model.signed_distance((samples.reshape(-1, 3) - c) @ T[:3, :3]).reshape(-1, n_s)
    return int(((sd < -margin_m).any(axis=1) & valid).sum())


def coverage_radius(points: np.ndarray, around, inlier_dist_m: float, factor: float) -> float:
    """The radius [m] within which a measured point must lie for a model point to count as seen: the inlier
    distance, or ``factor`` times the local point spacing when that is larger. The spacing is the median
    distance from the ``points`` (those a pose explains) to their third-nearest neighbour among the measured
    points (``around``: an ``nn.Index`` of them, the points themselves included): a disc of that radius holds
    three other points on average, ~1 / sqrt(points per unit area). On a surface fully seen at spacing s a
    model point is within ~s of a measured one; a fixed radius would make a sparsely scanned object look
    partly unseen. (The search cloud's 4 mm voxels measure 4.2-4.4 mm; the walls-kept 12,000-point clutter
    scenes' sparse objects 6-10 mm.)"""
    if factor <= 0 or len(points) < 4 or len(around) < 4:
        return inlier_dist_m
    _, d = around.knn(points[:: -(-len(points) // 256)], 4)  # the median of at most 256 of them
    return max(inlier_dist_m, factor * float(np.median(d[:, 3])))


def evaluate(model, mc: ModelCloud, T: np.ndarray, points: np.ndarray, normals: np.ndarray,
             origins: np.ndarray, viewpoints: np.ndarray, inlier_dist_m: float,
             rays: tuple[np.ndarray, ...] | None = None,
             also_hidden: np.ndarray | None = None, cover_factor: float = 0.0, index=None) -> Evidence:
    """All the evidence for one pose against the search cloud (points, normals, origins) [m]. ``rays``:
    (points, origins), or a ``ray_set``, to test free space with; None gives the cheap form (explained
    points and score only; support and see_through 0). ``also_hidden``: more measured points (e.g. the
    removed table) that count against the pose when inside the solid. With rays, every violating ray also
    costs the score one point. ``cover_factor``: support counts a model point as seen within
    ``coverage_radius`` (0: within the inlier distance), the spacing measured with ``index`` (an
    ``nn.Index`` of ``points``; None: built here)."""
    c = T[:3, 3]
    near = np.flatnonzero(row_norms(points - c) < model.bounding_radius_m + inlier_dist_m)
    ok, d = explained_mask(mc, T, points[near], normals[near], inlier_dist_m)
    ex = near[ok]
    n_inside = int(np.count_nonzero(deep_inside(model, (points[near] - c) @ T[:3, :3], inlier_dist_m)))
    score = float(np.sum(1.0 - (d[ok] / inlier_dist_m) ** 2)) - n_inside
    if rays is None:  # the cheap form, for coarse screening: no support, no free-space test
        return Evidence(ex, 0.0, 0.0, 0, score, n_inside)
    q = mc.points @ T[:3, :3].T + c
    vis = visible_mask(q, mc.normals @ T[:3, :3].T, viewpoints)
    n_vis = int(vis.sum())
    support, cover = 0.0, inlier_dist_m
    if n_vis and len(ex):

        if cover_factor > 0:
            cover = coverage_radius(points[ex], index if index is not None else Index(points), inlier_dist_m,
                                    cover_factor)
        _, d = Index(points[ex]).nearest(q[vis])
        support = float((d < cover).mean())
    n_thru = see_through_rays(model, T, rays[0], rays[1], inlier_dist_m, unit=tuple(rays[2:4]) or None)
    st = n_thru / max(1, n_thru + len(ex))
    if also_hidden is not None and len(also_hidden):
        h = also_hidden[row_norms(also_hidden - c) < model.bounding_radius_m]
        n_h = int(np.count_nonzero(deep_inside(model, (h - c) @ T[:3, :3], inlier_dist_m)))
        n_inside, score = n_inside + n_h, score - n_h
    return Evidence(ex, support, st, n_vis, score - n_thru, n_inside, cover)
