"""Time-optimal motions through blended corners, within the UR5e's joint velocity and acceleration limits.

A motion is the joint path between two stops (the start, a gripper dwell, the end): the dense polylines of
its segments (joint-space legs, the joint paths of straight TCP lines) joined end to end as ``Piece`` s.
Where two pieces meet at an angle (a via point, the pre-grasp, the end of the lift or of the retreat) the
corner is cut by a quintic Bezier from ``r`` before the vertex to ``r`` after it (joint-space arc length
[rad]), checked by the collision checkers of both pieces; a blocked blend is tried at half the radius, then a
quarter; a corner that cannot be blended is a stop (the motion is split there, rest to rest).

Timing (``time_path``): the path through the samples is a cubic spline in joint-space arc length
(``toppra.SplineInterpolator``; samples on a straight leg stay on it, a Bezier's are tangent to its legs) and
TOPP-RA (``toppra.algorithm.TOPPRA``) finds the fastest rest-to-rest timing along it under per-joint velocity
and acceleration bounds (a scan sweep's TCP speed bound enters as a joint velocity bound varying along the
path). The timed path is sampled every ``dt_s`` and measured as the sim and the message schema measure it
(``timing.limit_use``: finite differences, linear between waypoints); should a sample exceed a limit the
motion is stretched uniformly until none does. Times [s], angles [rad], lengths [m].
"""

from __future__ import annotations

import logging
import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.robot import T_FLANGE_TCP
from services.path.robot_parts import link_poses
from services.path.timing import limit_use

__all__ = ["BLEND_SHRINK", "Piece", "Stretch", "blend_pieces", "corner_angle", "time_path"]

logging.getLogger("toppra").setLevel(logging.WARNING)  # it logs every parametrisation at INFO

BLEND_SHRINK = (1.0, 0.5, 0.25)  # the radii a blocked blend is tried at, as shares of the first
_MIN_CORNER_RAD = math.radians(2.0)  # a smaller turn is no corner: the spline takes it as it is
_MARGIN = 0.97  # TOPP-RA's bounds as a share of the limits: its collocation holds them at grid points only
_T_FLANGE_TCP = np.asarray(T_FLANGE_TCP, dtype=float)


class Piece(NamedTuple):
    """Dense joint samples ``q`` (M, 6) [rad] of one leg or line (the first row: where the previous piece
    ended), the ``checkers`` a blend into or out of it must pass, a TCP speed bound on it [m/s] (a scan
    sweep's; None: the joint limits alone) and the share of its length a blend may take at either end (the
    approach keeps most of its straight line)."""

    q: np.ndarray
    checkers: tuple = ()
    tcp_speed_m_s: float | None = None
    blend_share: float = 0.45


class Stretch(NamedTuple):
    """One rest-to-rest stretch of a motion: samples ``q`` (N, 6), their TCP speed bound (N,) (inf: none),
    ``marks`` (the sample index where each piece of the stretch ends, the middle of a blend for a blended
    vertex), blends made and configurations checked."""

    q: np.ndarray
    caps: np.ndarray
    marks: list[int]
    n_blended: int
    n_checked: int


def _arc(Q: np.ndarray) -> np.ndarray:
    """Cumulative joint-space arc length (M,) [rad] of samples Q (M, 6)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])


def _at_length(Q: np.ndarray, s: np.ndarray, length: float) -> tuple[np.ndarray, int]:
    """The point at arc length ``length`` along Q (arc ``s``) and the index of the first sample beyond it."""
    i = int(np.searchsorted(s, length, side="right"))
    i = min(max(i, 1), len(Q) - 1)
    a = (length - s[i - 1]) / max(s[i] - s[i - 1], 1e-12)
    return Q[i - 1] + min(max(a, 0.0), 1.0) * (Q[i] - Q[i - 1]), i


def corner_angle(a: np.ndarray, b: np.ndarray) -> float:
    """The turn [rad] between the end of samples ``a`` and the start of samples ``b`` (joint space)."""
    da, db = a[-1] - a[-2], b[1] - b[0]
    na, nb = float(np.linalg.norm(da)), float(np.linalg.norm(db))
    if na < 1e-12 or nb < 1e-12:
        return 0.0
    return float(np.arccos(np.clip(da @ db / (na * nb), -1.0, 1.0)))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _bezier(A: np.ndarray, dA: np.ndarray, B: np.ndarray, dB: np.ndarray, r: float, step_rad: float) -> np.ndarray:
    """Samples of the quintic Bezier from A (unit tangent dA) to B (unit tangent dB), control points A,
    A + r/2 dA, A + r dA, B - r dB, B - r/2 dB, B, ends included, about ``step_rad`` apart: tangent to both
    pieces and without curvature where it meets them, so the path's first and second derivatives are
    continuous there (where they jump, the spline through the samples rings). On straight legs the middle
    control points are both the vertex."""
    n = max(4, math.ceil(2 * r / step_rad))
    u = np.linspace(0.0, 1.0, n + 1)[:, None]
    P = (A, A + r / 2 * dA, A + r * dA, B - r * dB, B - r / 2 * dB, B)
    w = [math.comb(5, k) * u**k * (1 - u) ** (5 - k) for k in range(6)]
    return sum(wk * Pk for wk, Pk in zip(w, P, strict=True))


def _blocked(Q: np.ndarray, checkers: tuple) -> tuple[bool, int]:
    n = 0
    for c in checkers:
        res = c.check_many(Q)
        n += res.n_checked
        if res.collides:
            return True, n
    return False, n


def blend_pieces(pieces: list[Piece], radius_rad: float, step_rad: float = 0.01) -> list[Stretch]:
    """The motion through ``pieces`` with its corners blended (each checked by both pieces' checkers), as
    rest-to-rest stretches: one, or more where a corner could not be blended."""
    qs = [np.asarray(p.q, dtype=float) for p in pieces]
    caps = [math.inf if p.tcp_speed_m_s is None else float(p.tcp_speed_m_s) for p in pieces]
    stretches: list[Stretch] = []
    cur: list[np.ndarray] = [qs[0]]
    cur_caps = [np.full(len(qs[0]), caps[0])]
    marks = [len(qs[0]) - 1]
    n_blended = n_checked = 0

    def close_stretch() -> None:
        Q = np.vstack([cur[0], *(c[1:] for c in cur[1:])])
        C = np.concatenate([cur_caps[0], *(c[1:] for c in cur_caps[1:])])
        stretches.append(Stretch(Q, C, list(marks), n_blended, n_checked))

    for k in range(1, len(qs)):
        a, b = cur[-1], qs[k]
        blended = False
        if len(a) >= 2 and len(b) >= 2 and corner_angle(a, b) > _MIN_CORNER_RAD and radius_rad > 0:
            sa, sb = _arc(a), _arc(b)
            for share in BLEND_SHRINK:
                r = min(radius_rad * share, pieces[k - 1].blend_share * sa[-1], pieces[k].blend_share * sb[-1])
                if r < 1e-4:
                    break
                A, ia = _at_length(a, sa, sa[-1] - r)
                B, ib = _at_length(b, sb, r)
                arc = _bezier(A, _unit(a[ia] - a[ia - 1]), B, _unit(b[ib] - b[ib - 1]), r, step_rad)
                hit, n = _blocked(arc, pieces[k - 1].checkers + pieces[k].checkers)
                n_checked += n
                if hit:
                    continue
                # the previous piece now ends at A; the blend is a piece of its own (no speed bound);
                # the vertex's mark moves to the blend's middle
                cur[-1] = np.vstack([a[:ia], A[None]]) if ia > 0 else A[None]
                cur_caps[-1] = np.concatenate([cur_caps[-1][:ia], cur_caps[-1][ia - 1:ia]])
                offset = sum(len(c) - 1 for c in cur[:-1]) + len(cur[-1]) - 1
                marks[-1] = offset + len(arc) // 2
                cur.append(arc)
                cur_caps.append(np.full(len(arc), math.inf))
                cur.append(np.vstack([B[None], b[ib:]]))
                cur_caps.append(np.full(len(b) - ib + 1, caps[k]))
                n_blended += 1
                blended = True
                break
        if not blended:
            if len(a) >= 2 and len(b) >= 2 and corner_angle(a, b) > _MIN_CORNER_RAD:
                close_stretch()  # a corner the spline cannot take: stop there
                cur, cur_caps, marks = [b], [np.full(len(b), caps[k])], []
                n_blended = n_checked = 0
                marks.append(len(b) - 1)
                continue
            cur.append(b)
            cur_caps.append(np.full(len(b), caps[k]))
        offset = sum(len(c) - 1 for c in cur)
        marks.append(offset)
    close_stretch()
    return stretches


def _tcp_points(Q: np.ndarray) -> np.ndarray:
    L = link_poses(Q)
    return L[:, 7, :3, :3] @ _T_FLANGE_TCP[:3, 3] + L[:, 7, :3, 3]


class Timed(NamedTuple):
    """A timed stretch: ``times`` (T,) from 0 [s], ``q`` (T, 6), and the time at each mark [s]."""

    times: np.ndarray
    q: np.ndarray
    mark_times: list[float]


def time_path(Q: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt_s: float = 0.01,
              caps: np.ndarray | None = None, marks: list[int] = ()) -> Timed:
    """The fastest rest-to-rest timing of the path through samples Q (N, 6) [rad] under ``vmax`` [rad/s] and
    ``amax`` [rad/s^2] (6,), and TCP speed bounds ``caps`` (N,) [m/s] (inf: none), sampled every ``dt_s``."""
    import toppra as ta
    import toppra.algorithm as algo

    Q = np.asarray(Q, dtype=float)
    idx = _spaced(Q, 2e-3)
    Qk = Q[idx]
    s = _arc(Qk)
    where = np.searchsorted(idx, np.asarray(list(marks), dtype=int), side="right") - 1  # marks on kept rows
    if len(Qk) < 2 or s[-1] < 1e-6:
        return Timed(np.array([0.0, 1e-3]), np.vstack([Q[0], Q[-1]]), [0.0] * len(marks))
    path = ta.SplineInterpolator(s, Qk)
    grid = _gridpoints(s)
    acc_c, vel_c = _constraints(np.asarray(vmax, dtype=float).tobytes(), np.asarray(amax, dtype=float).tobytes())
    cap = np.full(len(Qk), np.inf) if caps is None else np.asarray(caps, dtype=float)[idx]
    cons = [acc_c, _varying_velocity(path, grid, s, cap, vmax * _MARGIN) if np.isfinite(cap).any() else vel_c]
    inst = algo.TOPPRA(cons, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    if sd is None or not np.isfinite(sd).all():
        raise ValueError("TOPP-RA found no feasible timing along the path")
    sd = np.maximum(sd, 0.0)
    ds = np.diff(grid)
    t_grid = np.concatenate([[0.0], np.cumsum(2 * ds / np.maximum(sd[:-1] + sd[1:], 1e-12))])
    acc = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)  # constant path acceleration of each grid step
    T = float(t_grid[-1])
    n = max(2, math.ceil(T / dt_s))
    times = np.linspace(0.0, T, n + 1)
    k = np.clip(np.searchsorted(t_grid, times, side="right") - 1, 0, len(ds) - 1)
    tau = times - t_grid[k]
    s_t = np.clip(grid[k] + sd[k] * tau + 0.5 * acc[k] * tau**2, 0.0, s[-1])
    s_t[-1] = s[-1]
    q = path(s_t)
    q[0], q[-1] = Qk[0], Qk[-1]
    use = limit_use(times, q, vmax, amax)
    stretch = max(use.velocity, math.sqrt(max(use.acceleration, 0.0)))
    if stretch > 1.0:  # uniformly slower: velocity scales by 1/f, acceleration by 1/f^2
        times = times * stretch * 1.001
    mark_t = np.interp(s[np.clip(where, 0, len(s) - 1)], s_t, times).tolist() if len(marks) else []
    return Timed(times, q, mark_t)


@lru_cache(maxsize=8)
def _constraints(vmax: bytes, amax: bytes):
    """TOPP-RA's joint acceleration and velocity constraints at the margin, built once per limits (their
    constructors format the limits into strings: ~5 ms each)."""
    import toppra.constraint as constraint

    return (constraint.JointAccelerationConstraint(np.frombuffer(amax) * _MARGIN),
            constraint.JointVelocityConstraint(np.frombuffer(vmax) * _MARGIN))


def _spaced(Q: np.ndarray, min_rad: float) -> np.ndarray:
    """Indices of the samples at least ``min_rad`` [rad] from the one before, the ends always kept (nearly
    coincident knots, where a blend meets a leg, would make the spline ring)."""
    d = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    keep = np.concatenate([[True], d >= min_rad])
    keep[-1] = True
    idx = np.flatnonzero(keep)
    if len(idx) > 2 and np.linalg.norm(Q[idx[-1]] - Q[idx[-2]]) < min_rad:
        idx = np.delete(idx, -2)
    return idx


def _gridpoints(s: np.ndarray, step_rad: float = 0.02, min_points: int = 24) -> np.ndarray:
    """TOPP-RA's grid over [0, s_end]: at most ``step_rad`` apart, at least ``min_points``."""
    n = max(min_points, math.ceil(s[-1] / step_rad))
    return np.linspace(0.0, float(s[-1]), n + 1)


def _varying_velocity(path, grid: np.ndarray, s: np.ndarray, cap: np.ndarray, vmax: np.ndarray):
    """A joint velocity bound along the path holding the TCP speed under ``cap`` (per sample, [m/s]):
    |q_j'(s)| sd <= |q_j'(s)| cap / |p'(s)| for every joint, i.e. sd <= cap / |p'(s)|."""
    import toppra.constraint as constraint

    dq = path(grid, 1)  # (G, 6) dq/ds
    h = 1e-4
    p_plus, p_minus = _tcp_points(path(np.minimum(grid + h, s[-1]))), _tcp_points(path(np.maximum(grid - h, 0.0)))
    dp = np.linalg.norm(p_plus - p_minus, axis=1) / np.maximum(np.minimum(grid + h, s[-1])
                                                               - np.maximum(grid - h, 0.0), 1e-12)
    c = np.interp(grid, s, np.where(np.isfinite(cap), cap, 1e9))
    bound = np.minimum(np.abs(dq) * (c / np.maximum(dp, 1e-9))[:, None], vmax[None])
    bound = np.maximum(bound, 1e-6)
    table = {float(g): np.column_stack([-b, b]) for g, b in zip(grid, bound, strict=True)}

    def vlim(x: float) -> np.ndarray:
        got = table.get(float(x))
        if got is None:
            i = int(np.clip(np.searchsorted(grid, x), 0, len(grid) - 1))
            got = table[float(grid[i])]
        return got

    return constraint.JointVelocityConstraintVarying(vlim)
