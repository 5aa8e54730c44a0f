"""The scan's arm motions in robot time: rest-to-rest joint moves between views and sweeps along a view's
solved lines, within the UR5e's joint velocity and acceleration limits as the schema measures them
(``common.messages.limits``).

A move is a synchronised trapezoid on the straight joint line (every joint starts and stops together). A
sweep is a trapezoid along the polyline of its solved lines whose cruise passes one line a line period (the
view's designed density); the LRF casts a line every period throughout, the ramps included. A sweep that
bends more than the acceleration limit allows is slowed uniformly. Times [s], angles [rad].
"""

from __future__ import annotations

import math

import numpy as np

from common.messages.limits import joint_motion_problem
from common.robot import ACC_LIMITS, VEL_LIMITS

__all__ = ["SCAN_ACC_RAD_S2", "SCAN_VEL_RAD_S", "move_times", "rest_to_rest", "sweep_trajectory"]

SCAN_VEL_RAD_S = VEL_LIMITS * 0.97  # as the path service's motions: the servos track the speed fed forward
# (within 0.01 rad at pi rad/s and 5 rad/s^2, docs/THROUGHPUT.md); the margin as for the acceleration
SCAN_ACC_RAD_S2 = ACC_LIMITS * 0.97  # a margin for the float32 rounding the schema tolerates


def move_times(dq: np.ndarray, vmax: np.ndarray = SCAN_VEL_RAD_S, amax: np.ndarray = SCAN_ACC_RAD_S2) -> float:
    """Duration [s] of the synchronised rest-to-rest trapezoid over joint change ``dq`` (6,)."""
    d = np.abs(np.asarray(dq, dtype=float))
    t_tri = 2 * np.sqrt(d / amax)  # no cruise: accelerate half way, decelerate the rest
    t_trap = d / vmax + vmax / amax
    return float(np.where(d <= vmax**2 / amax, t_tri, t_trap).max())


def rest_to_rest(q0: np.ndarray, q1: np.ndarray, dt_s: float = 0.01, vmax: np.ndarray = SCAN_VEL_RAD_S,
                 amax: np.ndarray = SCAN_ACC_RAD_S2) -> tuple[np.ndarray, np.ndarray]:
    """(times (N,), q (N, 6)) of the straight joint move q0 -> q1, from rest to rest."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    T = move_times(q1 - q0, vmax, amax)
    if T < 1e-6:
        return np.array([0.0]), q0[None].copy()
    n = max(2, math.ceil(T / dt_s))
    t = np.linspace(0.0, T, n + 1)
    # the shared path parameter: the trapezoid of the joint that moves farthest (the limits are the same for
    # every joint, so it sets T), every other joint scaled by its share of the move (synchronised)
    j = int(np.argmax(np.abs(q1 - q0) / np.maximum(amax, 1e-12)))
    d, v, a = abs(q1[j] - q0[j]), vmax[j], amax[j]
    t_acc = min(math.sqrt(d / a), v / a)
    v_peak = a * t_acc
    s = np.where(t < t_acc, 0.5 * a * t**2,
                 np.where(t > T - t_acc, d - 0.5 * a * (T - t) ** 2, 0.5 * a * t_acc**2 + v_peak * (t - t_acc)))
    s = np.clip(s / max(d, 1e-12), 0.0, 1.0)
    s[-1] = 1.0
    return t, q0 + s[:, None] * (q1 - q0)


def _trapezoid(S: float, v: float, a: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, s) of a rest-to-rest trapezoid over distance S, speed <= v, acceleration <= a."""
    t_acc = min(math.sqrt(S / a), v / a)
    v_peak = a * t_acc
    T = 2 * t_acc + max(S - a * t_acc**2, 0.0) / v_peak
    t = np.linspace(0.0, T, max(2, math.ceil(T / dt_s)) + 1)
    s = np.where(t < t_acc, 0.5 * a * t**2,
                 np.where(t > T - t_acc, S - 0.5 * a * (T - t) ** 2, 0.5 * a * t_acc**2 + v_peak * (t - t_acc)))
    s[-1] = S
    return t, np.clip(s, 0.0, S)


def sweep_trajectory(q_lines: np.ndarray, period_s: float, dt_s: float = 0.01,
                     amax: np.ndarray = SCAN_ACC_RAD_S2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times (N,), q (N, 6), line times (K,)) of a sweep along ``q_lines`` (L, 6) (the viewpoint's solved
    lines, linear between them) from rest to rest: at the cruise the arm passes one solved line a period, and
    the LRF casts a line every period throughout (the ramps add lines, denser)."""
    Q = np.asarray(q_lines, dtype=float)
    if len(Q) < 2:
        return np.array([0.0]), Q.copy(), np.array([0.0])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    S = float(arc[-1])
    if S < 1e-9:
        return np.array([0.0]), Q[:1].copy(), np.array([0.0])
    dq_ds = np.abs(np.diff(Q, axis=0)) / np.maximum(np.diff(arc), 1e-12)[:, None]
    a_s = float((amax / np.maximum(dq_ds.max(axis=0), 1e-12)).min())  # path acceleration every joint allows
    v_s = S / (len(Q) - 1) / period_s
    for stretch in (1.0, 1.25, 1.6, 2.0, 3.0, 5.0):
        t, s = _trapezoid(S, v_s / stretch, a_s / stretch**2, dt_s)
        q = np.stack([np.interp(s, arc, Q[:, j]) for j in range(6)], axis=1)
        if joint_motion_problem(t, q) is None:
            return t, q, np.arange(0.0, t[-1] + 1e-9, period_s)
    raise ValueError(f"the sweep bends too sharply for the acceleration limits even at {stretch} x slower")
