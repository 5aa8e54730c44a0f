"""Reachability by closed-form IK (all 8 branches), joint limits, and the pre-grasp on the same branch.

For each candidate: the grasp's branches within the joint limits (turned to the turn nearest the waiting
posture, ``common.phi_s``) with their phi_s (Eq. 3); the pre-grasp's solution on the same branch, turned to
the turn nearest the grasp's, within limits and no joint moving more than ``max_jump_rad`` between the two
(a straight approach that flips the wrist is no straight approach). Angles [rad].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.ik import ik_tcp
from common.phi_s import nearest_turn, select_min_phi_s
from common.robot import Q_LOWER, Q_UPPER, Q_WAIT

__all__ = ["JOINT_LIMIT", "OK", "UNREACHABLE", "UNREACHABLE_PRE", "Reach", "reach"]

OK, UNREACHABLE, JOINT_LIMIT, UNREACHABLE_PRE = 0, 1, 2, 3


class Reach(NamedTuple):
    """Per candidate: ``status`` (N,) one of OK / UNREACHABLE / JOINT_LIMIT / UNREACHABLE_PRE; ``order``
    (N, 8) branches by ascending phi_s, ``usable`` (N, 8) grasp and pre-grasp both fine, ``phi`` (N, 8)
    [rad] (inf where unusable), ``q`` / ``q_pre`` (N, 8, 6) [rad]."""

    status: np.ndarray
    order: np.ndarray
    usable: np.ndarray
    phi: np.ndarray
    q: np.ndarray
    q_pre: np.ndarray


def reach(T_grasp: np.ndarray, T_pre: np.ndarray, max_jump_rad: float, q_wait: np.ndarray = Q_WAIT) -> Reach:
    """IK of grasps ``T_grasp`` and pre-grasps ``T_pre`` (N, 4, 4), base frame."""
    sol = ik_tcp(T_grasp)
    sel = select_min_phi_s(sol, q_wait)
    within_g = np.isfinite(sel.phi_all)
    pre = ik_tcp(T_pre)
    q_pre, within_p = nearest_turn(pre.q, sel.q_all, Q_LOWER, Q_UPPER)
    jump = np.abs(q_pre - sel.q_all).max(axis=2)
    pre_ok = pre.valid & within_p & (jump <= max_jump_rad)
    usable = within_g & pre_ok
    phi = np.where(usable, sel.phi_all, np.inf)
    status = np.full(len(T_grasp), OK)
    status[~usable.any(axis=1)] = UNREACHABLE_PRE
    status[~within_g.any(axis=1)] = JOINT_LIMIT
    status[~sol.valid.any(axis=1)] = UNREACHABLE
    return Reach(status, np.argsort(phi, axis=1, kind="stable"), usable, phi, sel.q_all, q_pre)
