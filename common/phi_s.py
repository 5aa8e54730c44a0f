"""The paper's motion cost phi_s (Eq. 3) and the choice of the IK branch that minimises it.

phi_s = sum over the 6 joints of |q_i - q_wait_i| [rad]. Each joint's solution is first moved by whole turns
(2 pi) to the turn nearest the waiting posture that lies within the joint limits; a branch with a joint that
no turn brings within limits is out of the operating range.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.ik import IkSolutions
from common.kinematics import validate_q
from common.robot import Q_LOWER, Q_UPPER, Q_WAIT

__all__ = ["PhiSelection", "nearest_turn", "phi_s", "select_min_phi_s"]

_TWO_PI = 2 * np.pi


def nearest_turn(q: np.ndarray, q_ref: np.ndarray = Q_WAIT, lower: np.ndarray = Q_LOWER,
                 upper: np.ndarray = Q_UPPER) -> tuple[np.ndarray, np.ndarray]:
    """Each joint of ``q`` (..., 6) moved by whole turns to the value nearest ``q_ref`` within
    [``lower``, ``upper``]; returns (moved q, within-limits mask (...,))."""
    q = np.asarray(q, dtype=float)
    k = np.round((q_ref - q) / _TWO_PI)
    best = q + k * _TWO_PI
    best_in = (best >= lower) & (best <= upper)
    best_cost = np.where(best_in, np.abs(best - q_ref), np.inf)
    for dk in (-1.0, 1.0):
        cand = q + (k + dk) * _TWO_PI
        cand_in = (cand >= lower) & (cand <= upper)
        cost = np.where(cand_in, np.abs(cand - q_ref), np.inf)
        better = cost < best_cost
        best = np.where(better, cand, best)
        best_cost = np.where(better, cost, best_cost)
    return best, np.isfinite(best_cost).all(axis=-1)


def phi_s(q: np.ndarray, q_wait: np.ndarray = Q_WAIT) -> np.ndarray:
    """phi_s [rad] of configurations ``q`` (..., 6) from ``q_wait`` (no turn adjustment)."""
    return np.abs(validate_q(q) - q_wait).sum(axis=-1)


class PhiSelection(NamedTuple):
    """Per pose: ``q`` (N, 6) the chosen configuration (turn-adjusted; NaN where none), ``phi_s`` (N,) [rad]
    (inf where none), ``branch`` (N,) the IK branch index (-1 where none), ``ok`` (N,), and the whole table
    ``q_all`` (N, 8, 6) / ``phi_all`` (N, 8) (inf for invalid or out-of-range branches)."""

    q: np.ndarray
    phi_s: np.ndarray
    branch: np.ndarray
    ok: np.ndarray
    q_all: np.ndarray
    phi_all: np.ndarray


def select_min_phi_s(sol: IkSolutions, q_wait: np.ndarray = Q_WAIT, lower: np.ndarray = Q_LOWER,
                     upper: np.ndarray = Q_UPPER) -> PhiSelection:
    """The branch of least phi_s per pose, among valid branches within the joint limits."""
    q_wait = validate_q(q_wait, "q_wait")
    q_all, within = nearest_turn(sol.q, q_wait, lower, upper)
    usable = sol.valid & within
    phi_all = np.where(usable, np.abs(q_all - q_wait).sum(axis=-1), np.inf)
    branch = np.argmin(phi_all, axis=1)
    rows = np.arange(len(branch))
    best = phi_all[rows, branch]
    ok = np.isfinite(best)
    q = np.where(ok[:, None], q_all[rows, branch], np.nan)
    return PhiSelection(q, best, np.where(ok, branch, -1), ok, q_all, phi_all)
