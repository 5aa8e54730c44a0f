"""Straight TCP lines (approach, lift, retreat) as joint paths through IK continuity.

The line from pose A to A translated by ``distance_m`` along ``direction`` (orientation fixed) is sampled
every ``step_m`` [m]; all 8 IK branches are solved for every sample at once (``common.ik.ik_tcp``), and the
path follows, from the start configuration, the solution nearest the previous sample (whole turns taken to
the nearest equivalent). A jump larger than ``max_jump_rad`` (a singularity or a lost branch), a sample with
no IK solution, or a joint outside its limits ends the line with a reason.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.ik import ik_tcp
from common.robot import Q_LOWER, Q_UPPER

__all__ = ["LinePath", "line_poses", "static_line", "straight_line"]

_TWO_PI = 2 * np.pi


class LinePath(NamedTuple):
    """``q`` (M, 6) [rad] along the line (start included); ``ok`` and, when not, the ``reason``."""

    q: np.ndarray
    ok: bool
    reason: str = ""


def line_poses(T_start: np.ndarray, direction: np.ndarray, distance_m: float, step_m: float) -> np.ndarray:
    """Poses (M, 4, 4) from ``T_start`` moved along unit ``direction`` [m], M >= 2 (ends included)."""
    n = max(1, math.ceil(distance_m / step_m))
    s = np.linspace(0.0, distance_m, n + 1)
    T = np.repeat(np.asarray(T_start, dtype=float)[None], n + 1, axis=0)
    T[:, :3, 3] += s[:, None] * np.asarray(direction, dtype=float)[None]
    return T


@lru_cache(maxsize=64)
def _line_ik(T_flat: tuple[float, ...], direction: tuple[float, ...], distance_m: float, step_m: float):
    """IK of a line's samples after the first, cached: every branch of a grasp walks the same line, and the
    retreat from the place pose repeats from request to request (IK costs ~0.4 ms a call)."""
    T = line_poses(np.array(T_flat).reshape(4, 4), np.array(direction), distance_m, step_m)
    return ik_tcp(T[1:])


def _follow(q0: np.ndarray, qs: np.ndarray, valid: np.ndarray, step_m: float,
            max_jump_rad: float) -> LinePath:
    """Nearest-solution tracking, sample by sample (the robust path near singularities)."""
    out = [q0]
    prev = q0
    for k in range(len(qs)):
        if not valid[k].any():
            return LinePath(np.array(out), False, f"no IK solution {(k + 1) * step_m:.3f} m along the line")
        d = qs[k][valid[k]] - prev
        d = (d + np.pi) % _TWO_PI - np.pi  # the nearest turn of each joint
        j = int(np.argmin(np.abs(d).max(axis=1)))
        jump = float(np.abs(d[j]).max())
        if jump > max_jump_rad:
            return LinePath(np.array(out), False, f"IK jump of {jump:.2f} rad {(k + 1) * step_m:.3f} m along the "
                            "line (singularity)")
        prev = prev + d[j]
        out.append(prev)
    return LinePath(np.array(out), True)


def straight_line(q_start: np.ndarray, T_start: np.ndarray, direction: np.ndarray, distance_m: float,
                  step_m: float, max_jump_rad: float, branch: int | None = None) -> LinePath:
    """The joint path of a straight TCP line starting at configuration ``q_start`` (which must reach
    ``T_start``). With ``branch`` (the IK branch of ``q_start``), that branch is followed in one
    vectorised pass when it stays valid and continuous; otherwise sample by sample."""
    q0 = np.asarray(q_start, dtype=float)
    sol = _line_ik(tuple(np.asarray(T_start, dtype=float).ravel()), tuple(np.asarray(direction, dtype=float)),
                   float(distance_m), float(step_m))
    path = None
    if branch is not None and branch >= 0 and sol.valid[:, branch].all():
        d = np.diff(np.vstack([q0, sol.q[:, branch]]), axis=0)
        d = (d + np.pi) % _TWO_PI - np.pi
        if np.abs(d).max() <= max_jump_rad:
            path = LinePath(q0 + np.vstack([np.zeros(6), np.cumsum(d, axis=0)]), True)
    if path is None:
        path = _follow(q0, sol.q, sol.valid, step_m, max_jump_rad)
        if not path.ok:
            return path
    out = path.q
    bad = np.flatnonzero(((out < Q_LOWER) | (out > Q_UPPER)).any(axis=1))
    if len(bad):
        return LinePath(out[:bad[0]], False, f"joint limit {bad[0] * step_m:.3f} m along the line")
    return path


def static_line(q_start: np.ndarray, T_start: np.ndarray, direction: np.ndarray, distance_m: float,
                step_m: float, max_jump_rad: float, branch: int | None = None) -> tuple[LinePath, np.ndarray | None]:
    """``straight_line`` of a line that repeats from request to request (the retreat from the place pose),
    with the link poses of its samples (``robot_parts.link_poses``; None when not ok); cached by value,
    the arrays read-only."""
    return _static_line(tuple(np.asarray(q_start, dtype=float).tolist()),
                        tuple(np.asarray(T_start, dtype=float).ravel().tolist()),
                        tuple(np.asarray(direction, dtype=float).tolist()), float(distance_m), float(step_m),
                        float(max_jump_rad), branch)


@lru_cache(maxsize=32)
def _static_line(q_start: tuple[float, ...], T_flat: tuple[float, ...], direction: tuple[float, ...],
                 distance_m: float, step_m: float, max_jump_rad: float,
                 branch: int | None) -> tuple[LinePath, np.ndarray | None]:
    from services.path.robot_parts import link_poses

    line = straight_line(np.array(q_start), np.array(T_flat).reshape(4, 4), np.array(direction), distance_m,
                         step_m, max_jump_rad, branch)
    line.q.setflags(write=False)
    links = link_poses(line.q) if line.ok else None
    if links is not None:
        links.setflags(write=False)
    return line, links
