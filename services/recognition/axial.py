"""Along-axis line search. Point-to-plane ICP on a long object is blind along its axis except through the
few cap points, and a shift larger than the gate cannot be pulled back. So the pose is also scored at
shifts along its own z axis and the best kept. Score: the explained-point score of ``verify`` (tight fits
count more; points the solid would hide count against)."""

from __future__ import annotations

import numpy as np

from services.recognition.icp import ModelCloud
from services.recognition.verify import deep_inside, deep_inside_along_z, explained_mask, surface_distance_normal

__all__ = ["axial_score", "axial_search"]


def axial_score(model, mc: ModelCloud, T: np.ndarray, points: np.ndarray, normals: np.ndarray,
                inlier_dist_m: float) -> float:
    """Sum of (1 - (d / inlier)^2) over explained points minus the points inside the solid."""
    ok, d = explained_mask(mc, T, points, normals, inlier_dist_m)
    inside = deep_inside(model, (points - T[:3, 3]) @ T[:3, :3], inlier_dist_m)
    return float(np.sum(1.0 - (d[ok] / inlier_dist_m) ** 2) - inside.sum())


def axial_search(model, mc: ModelCloud, T: np.ndarray, points: np.ndarray, normals: np.ndarray,
                 inlier_dist_m: float, span_m: float = 0.045, step_m: float = 0.002,
                 max_points: int = 800) -> np.ndarray:
    """``T`` moved along its z axis by the shift in [-span, span] [m] that scores best: a coarse pass at
    3 ``step_m``, then ``step_m`` around its best; on a plateau of equal scores, its middle (a tie of two
    apart: the smaller shift first). At most ``max_points``
    points (every k-th) are scored. For a cylinder or a square pillar the distances and normals are the
    exact surface's: a sampled model's nearest-sample normal flips at edges as the samples slide past the
    points, and that noise (a few points per shift) can outweigh what the ends say."""
    if len(points) > max_points:
        k = -(-len(points) // max_points)
        points, normals = points[::k], normals[::k]

    # in the model frame a shift s along z moves the points by -s: every shift scored in one batch
    pm = (points - T[:3, 3]) @ T[:3, :3]
    nm = normals @ T[:3, :3]
    cos = np.cos(np.radians(50.0))  # explained_mask's normal test

    def best_of(shifts: np.ndarray) -> tuple[float, float]:
        shifts = shifts[np.argsort(np.abs(shifts), kind="stable")]
        q = pm[None, :, :] - shifts[:, None, None] * np.array([0.0, 0.0, 1.0])  # (S, P, 3)
        exact = surface_distance_normal(model, q)  # a cylinder or a box: exact distances and normals
        if exact is None:
            idx, d = mc.index.nearest(q.reshape(-1, 3))
            d, surface_normal = d.reshape(q.shape[:2]), mc.normals[idx].reshape(q.shape)
        else:
            d, surface_normal = exact
        ok = (d < inlier_dist_m) & (np.einsum("spj,pj->sp", surface_normal, nm) > cos)
        inside = deep_inside_along_z(model, pm, shifts, inlier_dist_m)
        gain = np.where(ok, 1.0 - (np.where(ok, d, 0.0) / inlier_dist_m) ** 2, 0.0)
        scores = gain.sum(axis=1) - inside.sum(axis=1)
        best, best_s = 0.0, -np.inf
        for s, sc in zip(shifts, scores, strict=True):
            if sc > best_s + 1e-9:
                best, best_s = float(s), float(sc)
        # on a plateau (rows of points a few mm apart leave a range of shifts scoring the same), its middle
        order = np.argsort(shifts)
        s_sorted, top = shifts[order], scores[order] >= best_s - 1e-9
        i = int(np.flatnonzero(s_sorted == best)[0])
        lo, hi = i, i
        while lo > 0 and top[lo - 1]:
            lo -= 1
        while hi < len(top) - 1 and top[hi + 1]:
            hi += 1
        return float(0.5 * (s_sorted[lo] + s_sorted[hi])), best_s

    s0, _ = best_of(np.arange(-span_m, span_m + 1e-12, 3 * step_m))
    s1, _ = best_of(s0 + np.arange(-3, 4) * step_m)
    out = T.copy()
    out[:3, 3] = T[:3, 3] + s1 * T[:3, 2]
    return out
