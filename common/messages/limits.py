"""What the arm can physically do, as checks the message schemas run: joint positions within the UR5e's ranges,
and a timed trajectory's joint velocity and acceleration within its limits (``common.robot``).

Velocity and acceleration are measured as the executor moves (``sim.execute``: linear between waypoints,
from rest and to rest): the velocity of each piece, and the change of velocity between pieces over the mean of
their durations (the first from rest, the last to rest). The path planner times its trajectories with
TOPP-RA at a share of the velocity limits and 97 % of the acceleration limits (``services/path/motion.py``),
measured the same way before it replies; what exceeds them is not a plan the arm can follow. Errors name the
field, the waypoint and the joint.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import AfterValidator

from common.robot import ACC_LIMITS, JOINT_NAMES, Q_LOWER, Q_UPPER, VEL_LIMITS

__all__ = ["LIMIT_TOLERANCE", "MAX_WAYPOINTS", "JointsRad", "joint_motion_problem", "joint_range_problem"]

LIMIT_TOLERANCE = 1e-3  # share: rounding of float32 waypoints and of times
MAX_WAYPOINTS = 100_000  # a 600 s trajectory at one waypoint per 6 ms


def joint_range_problem(q: np.ndarray, field: str) -> str | None:
    """Why ``q`` ((N, 6) or (6,) [rad]) is outside the joint ranges, or None."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[-1] != 6:
        return f"{field}: expected 6 joints, got {q.shape[-1]}"
    if not np.isfinite(q).all():
        i, j = np.argwhere(~np.isfinite(q))[0]
        return f"{field}: waypoint {i} {JOINT_NAMES[j]} is {q[i, j]} (not finite)"
    bad = (q < Q_LOWER - 1e-9) | (q > Q_UPPER + 1e-9)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        return (f"{field}: waypoint {i} {JOINT_NAMES[j]} = {q[i, j]:.4f} rad is outside its range "
                f"[{Q_LOWER[j]:.4f}, {Q_UPPER[j]:.4f}] rad")
    return None


def joint_motion_problem(times_s: np.ndarray, q: np.ndarray, field: str = "q_rad") -> str | None:
    """Why the trajectory (times (N,) [s], waypoints (N, 6) [rad]) exceeds the joint velocity or acceleration
    limits, or None."""
    t, q = np.asarray(times_s, dtype=float), np.asarray(q, dtype=float)
    if len(t) < 2:
        return None
    dt = np.diff(t)
    v = np.zeros((len(dt) + 2, 6))  # at rest before and after
    v[1:-1] = np.diff(q, axis=0) / np.maximum(dt, 1e-12)[:, None]
    over = np.abs(v) > VEL_LIMITS * (1 + LIMIT_TOLERANCE)
    if over.any():
        i, j = np.argwhere(over)[0]
        return (f"{field}: {JOINT_NAMES[j]} moves at {abs(v[i, j]):.3f} rad/s between waypoints {i - 1} and {i} "
                f"(t = {t[i - 1]:.4f} .. {t[i]:.4f} s); its limit is {VEL_LIMITS[j]:.3f} rad/s")
    dtm = np.concatenate([[dt[0]], (dt[:-1] + dt[1:]) / 2, [dt[-1]]])
    a = np.diff(v, axis=0) / np.maximum(dtm, 1e-12)[:, None]
    over = np.abs(a) > ACC_LIMITS * (1 + LIMIT_TOLERANCE)
    if over.any():
        i, j = np.argwhere(over)[0]
        return (f"{field}: {JOINT_NAMES[j]} accelerates at {abs(a[i, j]):.3f} rad/s^2 at waypoint {i} "
                f"(t = {t[i]:.4f} s); its limit is {ACC_LIMITS[j]:.3f} rad/s^2")
    return None


def _in_range(v: tuple[float, ...]) -> tuple[float, ...]:
    problem = joint_range_problem(np.asarray(v), "joints")
    if problem:
        raise ValueError(problem.removeprefix("joints: waypoint 0 "))
    return v


JointsRad = Annotated[tuple[float, float, float, float, float, float], AfterValidator(_in_range)]
"""Six finite joint angles within the UR5e's ranges [rad] (a request's configuration)."""
