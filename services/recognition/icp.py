"""ICP variants. Poses are 4x4 ``T_base_object``; lengths in metres.

- ``icp_paper``: the paper's fit (section 2.3) — model points to measured points, point-to-point, using only
  the model points that face a viewpoint (Eq. 2, recomputed every iteration), scored by Eq. 1.
- ``refine``: measured points to the model surface, point-to-plane on the model's exact normals, each
  measured point matched only to model points that face *its own* sensor origin (Eq. 2 per point), with
  Tukey weights on an adaptive scale and a shrinking gate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.recognition.nn import GridIndex, Index
from services.recognition.visibility import visible_mask

__all__ = ["FitResult", "ModelCloud", "icp_paper", "kabsch", "refine"]


@dataclass(frozen=True)
class ModelCloud:
    """A model sampled in its own frame: points, outward unit normals, and a lookup-grid index over the
    model's box grown by ``margin_m`` (queries further out find nothing, which every gate wants anyway)."""

    points: np.ndarray
    normals: np.ndarray
    index: GridIndex
    offsets: np.ndarray  # q . n of every point [m]: its tangent plane is {x : x . n = offset}
    normals_t: np.ndarray = field(init=False, repr=False, compare=False)  # (3, N), see ``refine``

    def __post_init__(self):
        object.__setattr__(self, "normals_t", np.ascontiguousarray(self.normals.T))

    @classmethod
    def sample(cls, model, spacing_m: float, seed: int = 0, margin_m: float = 0.025, k: int = 4) -> ModelCloud:
        p, n = model.sample_surface(spacing_m, seed)
        p = np.asarray(p, float)
        n = np.asarray(n, float)
        return cls(p, n, GridIndex(p, max(0.002, 0.5 * spacing_m), margin_m, k), np.einsum("ij,ij->i", p, n))


@dataclass(frozen=True)
class FitResult:
    """An ICP outcome: pose, inlier count (points inside the last gate), RMS residual [m], iterations run."""

    T: np.ndarray
    n_inliers: int
    rms_m: float
    iterations: int
    converged: bool


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Rigid 4x4 transform minimising sum |T src - dst|^2 (Kabsch/Umeyama without scale)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    U, _, Vt = np.linalg.svd((src - cs).T @ (dst - cd))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cd - R @ cs
    return T


_EYE6 = np.eye(6)


def _median(x: np.ndarray) -> float:
    """``np.median`` of a 1-D array by ``np.partition``: a fifth of its cost on the inner loop's small arrays.
    With ``_cross_rows``, recognition's median per scene is 9 % lower than with ``np.median`` and
    ``np.cross`` (interleaved A/B over the 48 check scenes)."""
    k = len(x) // 2
    if len(x) % 2:
        return float(np.partition(x, k)[k])
    low, high = np.partition(x, (k - 1, k))[k - 1:k + 1]
    return float(0.5 * (low + high))


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (N, 3) rows, written out: half its cost here (see ``_median``)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


def _rotation(w: np.ndarray) -> tuple[np.ndarray, float]:
    """3x3 rotation of a small rotation vector ``w`` [rad] via Rodrigues (a twist's translation is its v),
    and its angle [rad]."""
    th = float(np.linalg.norm(w))
    wx, wy, wz = w.tolist()
    K = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    if th < 1e-12:
        return np.eye(3) + K, th
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * (K @ K), th


def icp_paper(model: ModelCloud, scene: Index, T0: np.ndarray, viewpoints: np.ndarray,
              iterations: int, tol_mm: float = 0.01) -> tuple[np.ndarray, float, int, bool]:
    """The paper's multi-start unit: returns (T, e [mm] by Eq. 1, N used model points, converged)."""
    T, e_prev, e, n_used = T0.copy(), np.inf, np.inf, 0
    for _ in range(iterations):
        q = model.points @ T[:3, :3].T + T[:3, 3]
        nq = model.normals @ T[:3, :3].T
        used = visible_mask(q, nq, viewpoints)
        n_used = int(used.sum())
        if n_used < 3:
            return T, float("inf"), n_used, False
        idx, d = scene.nearest(q[used])
        e = float(d.mean() * 1000.0)
        if abs(e_prev - e) < tol_mm:
            return T, e, n_used, True
        e_prev = e
        T = kabsch(q[used], scene.points[idx]) @ T
    return T, e, n_used, False


def refine(model: ModelCloud, points: np.ndarray, origins: np.ndarray, T0: np.ndarray, iterations: int,
           gate0_m: float = 0.015, gate1_m: float = 0.006, min_scale_m: float = 0.002,
           free_roll: bool = False) -> FitResult:
    """Point-to-plane fit of measured ``points`` (base, with their sensor ``origins``) onto ``model``.

    ``free_roll``: the model is symmetric about its z axis, so the roll is left where it is (not solved).
    """
    T = T0.copy()
    n_in, rms, converged, it = 0, np.inf, False, 0
    for it in range(1, iterations + 1):
        gate = gate0_m + (gate1_m - gate0_m) * min(1.0, (it - 1) / max(1, iterations - 2))
        R, t = T[:3, :3], T[:3, 3]
        pm = (points - t) @ R  # into the model frame
        om = (origins - t) @ R
        idx, d = model.index.knn(pm)  # (P, k) candidates; idx -1 rows have d = inf
        # Eq. 2 for each point's own origin: a candidate q faces it when (q - o) . n < 0, with q . n
        # precomputed per model point (``offsets``). The candidates' normals are gathered a coordinate at
        # a time (3, P, k), as ``GridIndex.knn`` gathers points, for the same reason
        n_dot_o = np.einsum("jpk,pj->pk", model.normals_t.take(idx, axis=1), om)
        facing = model.offsets[idx] < n_dot_o
        d[~facing] = np.inf
        rows, best = np.arange(len(d)), d.argmin(axis=1)
        sel = d[rows, best] < gate
        n_in = int(np.count_nonzero(sel))
        if n_in < 6:
            return FitResult(T, n_in, float("inf"), it, False)
        j = idx[rows[sel], best[sel]]
        p, n = pm[sel], model.normals[j]
        r = np.einsum("ij,ij->i", p, n) - model.offsets[j]  # point-to-plane residuals [m]
        scale = max(min_scale_m, 4.685 * 1.4826 * _median(np.abs(r - _median(r))))
        w = np.maximum(1 - (r / scale) ** 2, 0) ** 2  # Tukey weights
        J = np.hstack([_cross_rows(p, n), n])  # d r / d (rotation, translation) of the twist
        Jw = J * w[:, None]
        H = Jw.T @ J
        H += (1e-6 * np.trace(H) / 6 + 1e-12) * _EYE6
        g = Jw.T @ r
        if free_roll:
            H[2, :], H[:, 2], H[2, 2] = 0.0, 0.0, 1.0
            g[2] = 0.0
        x = np.linalg.solve(H, -g)
        R_step, angle = _rotation(x[:3])
        Rt = R_step.T  # the inverse of the twist's transform, directly
        Dinv = np.eye(4)
        Dinv[:3, :3], Dinv[:3, 3] = Rt, -Rt @ x[3:]
        T = T @ Dinv
        if it > iterations // 2 and angle < 1e-3 and np.linalg.norm(x[3:]) < 1e-4:
            converged = True
            break
    if it:  # the RMS of the last iteration's weighted residuals
        rms = float(np.sqrt(np.sum(w * r * r) / max(w.sum(), 1e-12)))
    return FitResult(T, n_in, rms, it, converged)
