"""Limit measures and the rest-to-rest trapezoid (the reference ``services.path.motion``'s TOPP-RA timing is
measured against, and how a plan was timed before it).

Each polyline (a joint-space leg, or the joint path of a straight TCP line) starts and ends at rest and is
timed with one trapezoidal profile of a path parameter u shared by all joints, so the joints move
synchronised and arrive together. u is the time each piece would take with its slowest joint at the
velocity limit, so du/dt <= 1 keeps every joint within its velocity limit; the acceleration bound on u is
the tightest over the joints and pieces. The sampled trajectory is then measured by finite differences
(linear interpolation between waypoints, as the executor does) and stretched uniformly if a corner of the
polyline still exceeds a limit. Times [s], angles [rad].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["LimitUse", "limit_use", "time_polyline"]


class LimitUse(NamedTuple):
    """Largest finite-difference velocity and acceleration as shares of the limits given (<= 1: within)."""

    velocity: float
    acceleration: float


def _profile_times(u: np.ndarray, alpha: float) -> np.ndarray:
    """Times at path positions ``u`` (increasing, u[0] = 0) of a rest-to-rest trapezoid, du/dt <= 1,
    d2u/dt2 <= ``alpha``."""
    U = float(u[-1])
    if U <= 0.0:
        return np.zeros_like(u)
    u_acc = 0.5 / alpha  # distance to reach du/dt = 1
    if U < 2 * u_acc:  # triangular
        peak_u = U / 2
        t_half = np.sqrt(2 * peak_u / alpha)
        up = np.sqrt(2 * np.minimum(u, peak_u) / alpha)
        down = 2 * t_half - np.sqrt(2 * np.maximum(U - u, 0.0) / alpha)
        return np.where(u <= peak_u, up, down)
    t_acc = 1.0 / alpha
    t_total = U + t_acc  # cruise (U - 2 u_acc) + two ramps of t_acc each
    t = np.where(u <= u_acc, np.sqrt(2 * u / alpha), t_acc + (u - u_acc))
    return np.where(u >= U - u_acc, t_total - np.sqrt(2 * np.maximum(U - u, 0.0) / alpha), t)


def limit_use(times: np.ndarray, q: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
              dq: np.ndarray | None = None) -> LimitUse:
    """Finite-difference velocity / acceleration of waypoints ``q`` (M, 6) at ``times`` (M,), resting before
    and after, as shares of ``vmax`` / ``amax`` (6,). Repeated waypoints (dwells) count as rest. ``dq``:
    ``np.diff(q, axis=0)`` if the caller has it."""
    t, q = np.asarray(times, dtype=float), np.asarray(q, dtype=float)
    if len(t) < 2:
        return LimitUse(0.0, 0.0)
    dt = np.diff(t)
    m = len(dt)
    v = np.zeros((m + 2, 6))  # at rest before and after
    np.divide(np.diff(q, axis=0) if dq is None else dq, np.maximum(dt, 1e-12)[:, None], out=v[1:-1])
    dtm = np.empty(m + 1)
    dtm[0], dtm[-1] = dt[0], dt[-1]
    np.divide(dt[:-1] + dt[1:], 2, out=dtm[1:-1])
    a = np.diff(v, axis=0) / np.maximum(dtm, 1e-12)[:, None]
    return LimitUse(float((np.abs(v) / vmax).max()), float((np.abs(a) / amax).max()))


def time_polyline(Q: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Times (M,) [s] from 0 for waypoints ``Q`` (M, 6), rest to rest, within ``vmax`` [rad/s] and
    ``amax`` [rad/s^2] (6,) measured by finite differences."""
    Q = np.asarray(Q, dtype=float)
    dq = np.diff(Q, axis=0)
    tau = (np.abs(dq) / vmax).max(axis=1)  # (M-1,) time of each piece at the velocity limit
    keep = tau > 1e-12
    if not keep.any():
        return np.arange(len(Q)) * 1e-3  # a still polyline: strictly increasing, negligible
    dqdu = np.abs(dq[keep]) / tau[keep, None]
    alpha = float((amax / np.maximum(dqdu.max(axis=0), 1e-12)).min())
    u = np.concatenate([[0.0], np.cumsum(np.where(keep, tau, 0.0))])
    t = _profile_times(u, alpha)
    t = np.maximum.accumulate(t)
    t += np.arange(len(t)) * 1e-9  # strictly increasing even over still pieces
    for _ in range(4):
        use = limit_use(t, Q, vmax, amax, dq)
        stretch = max(use.velocity, np.sqrt(use.acceleration))
        if stretch <= 1.0:
            break
        t = t * stretch * 1.01
    return t
