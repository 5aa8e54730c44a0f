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
    normals_t: np.ndarray = field(init=False, repr=False, compare=False)  # (3, N): gathered in one go

    def __post_init__(self):
        object.__setattr__(self, "normals_t", np.ascontiguousarray(self.normals.T))

    @classmethod
    def sample(cls, model, spacing_m: float, seed: int = 0, margin_m: float = 0.025) -> ModelCloud:
        p, n = model.sample_surface(spacing_m, seed)
        p = np.asarray(p, float)
        n = np.asarray(n, float)
        return cls(p, n, GridIndex(p, max(0.002, 0.5 * spacing_m), margin_m, 4), np.einsum("ij,ij->i", p, n))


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
    """np.median of a 1-D array, by partition (cheaper on the small arrays of the inner loop)."""
    n = len(x)
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    p = np.partition(x, (k - 1, k))
    return float(0.5 * (p[k - 1] + p[k]))


_EYE3 = np.eye(3)


def _rotation(w: np.ndarray) -> tuple[np.ndarray, float]:
    """3x3 rotation of a small rotation vector ``w`` [rad] via Rodrigues (a twist's translation is its v),
    and the angle ``np.linalg.norm(w)``."""
    th = np.linalg.norm(w)
    w0, w1, w2 = w.tolist()
    K = np.array([[0, -w2, w1], [w2, 0, -w0], [-w1, w0, 0]])
    return (_EYE3 + K if th < 1e-12 else (_EYE3 + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * (K @ K))), th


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
    index, normals, normals_t, offsets = model.index, model.normals, model.normals_t, model.offsets
    rows = np.arange(0, len(points) * index.k, index.k)  # flat index of each row's first candidate
    for it in range(1, iterations + 1):
        gate = gate0_m + (gate1_m - gate0_m) * min(1.0, (it - 1) / max(1, iterations - 2))
        R, t = T[:3, :3], T[:3, 3]
        pm = (points - t) @ R  # into the model frame
        om = (origins - t) @ R
        idx, d = index.knn(pm)  # (P, k); idx -1 rows have d = inf
        # Eq. 2 for each point's own origin: (q - o) . n < 0, with q . n precomputed per model point (finite
        # values: not facing is a difference >= 0); n . o bit for bit as np.einsum("pkj,pj->pk", n, o), which
        # sums (x + z) + y
        prod = normals_t.take(idx, axis=1)
        prod *= om.T[:, :, None]
        d[offsets.take(idx) - ((prod[0] + prod[2]) + prod[1]) >= 0] = np.inf
        best = d.argmin(axis=1)
        best += rows  # flat index of each row's best
        sel = d.take(best) < gate
        n_in = int(np.count_nonzero(sel))
        if n_in < 6:
            return FitResult(T, n_in, float("inf"), it, False)
        j = idx.take(best[sel])
        p, n = pm[sel], normals.take(j, axis=0)
        pn = p * n  # the residual p . n - offset; the dot bit for bit as np.einsum("ij,ij->i", p, n)
        r = ((pn[:, 0] + pn[:, 2]) + pn[:, 1]) - offsets.take(j)
        scale = max(min_scale_m, 4.685 * 1.4826 * _median(np.abs(r - _median(r))))
        w = np.maximum(1 - (r / scale) ** 2, 0) ** 2
        J = np.empty((len(p), 6))
        J[:, 0] = p[:, 1] * n[:, 2] - p[:, 2] * n[:, 1]
        J[:, 1] = p[:, 2] * n[:, 0] - p[:, 0] * n[:, 2]
        J[:, 2] = p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]
        J[:, 3:] = n
        Jw = J * w[:, None]
        H = Jw.T @ J
        H += (1e-6 * H.trace() / 6 + 1e-12) * _EYE6
        if free_roll:
            H[2, :], H[:, 2], H[2, 2] = 0.0, 0.0, 1.0
        g = Jw.T @ r
        if free_roll:
            g[2] = 0.0
        x = np.linalg.solve(H, -g)
        Rr, th = _rotation(x[:3])
        Rt = Rr.T  # the inverse of the twist's transform, directly
        Dinv = np.eye(4)
        Dinv[:3, :3], Dinv[:3, 3] = Rt, -Rt @ x[3:]
        T = T @ Dinv
        if it > iterations // 2 and th < 1e-3 and np.linalg.norm(x[3:]) < 1e-4:
            converged = True
            break
    if it:  # the RMS of the last iteration's weighted residuals
        rms = float(np.sqrt(np.sum(w * r * r) / max(w.sum(), 1e-12)))
    return FitResult(T, n_in, rms, it, converged)
