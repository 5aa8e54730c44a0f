"""Dense joint-space interpolation: the configurations a straight joint-space leg is checked at.

A leg from ``qa`` to ``qb`` is sampled so that no joint moves more than ``joint_step_rad`` [rad] and the TCP
travels at most ``tcp_step_m`` [m] between consecutive samples (the chord is measured on a first sampling
and the leg resampled finer where needed), both ends included.
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache

import numpy as np

from common.robot import T_FLANGE_TCP
from services.path.robot_parts import link_poses

_T_FLANGE_TCP = np.asarray(T_FLANGE_TCP, dtype=float)

__all__ = ["dense_leg", "densify", "leg_cost", "route_cost", "route_samples", "static_leg"]


def dense_leg(qa: np.ndarray, qb: np.ndarray, joint_step_rad: float,
              tcp_step_m: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Samples (M, 6) [rad] of the straight leg qa -> qb, ends included (M >= 2), and their link poses
    (M, 8, 4, 4) (``robot_parts.link_poses``) when the first sampling was fine enough (else None): the
    checker then needs no FK of its own."""
    qa, qb = np.asarray(qa, dtype=float), np.asarray(qb, dtype=float)
    n = max(1, math.ceil(float(np.abs(qb - qa).max()) / joint_step_rad))
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    Q = qa + s * (qb - qa)
    L = link_poses(Q)
    p = L[:, 7, :3, :3] @ _T_FLANGE_TCP[:3, 3] + L[:, 7, :3, 3]  # TCP positions
    chord = float(np.linalg.norm(np.diff(p, axis=0), axis=1).max())
    if chord > tcp_step_m:
        n = math.ceil(n * chord / tcp_step_m * 1.05)  # chords shrink about linearly with the step
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        return qa + s * (qb - qa), None
    return Q, L


def static_leg(qa: np.ndarray, qb: np.ndarray, joint_step_rad: float,
               tcp_step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``dense_leg`` of a leg whose ends repeat from request to request (sub-targets, the waiting posture,
    the place and its retreat, the current posture at the waiting one), with the link poses always
    (read-only, cached by value: the same arrays the checker would compute)."""
    return _static_leg(tuple(np.asarray(qa, dtype=float).tolist()), tuple(np.asarray(qb, dtype=float).tolist()),
                       float(joint_step_rad), float(tcp_step_m))


@lru_cache(maxsize=64)
def _static_leg(qa: tuple[float, ...], qb: tuple[float, ...], joint_step_rad: float,
                tcp_step_m: float) -> tuple[np.ndarray, np.ndarray]:
    Q, L = dense_leg(np.array(qa), np.array(qb), joint_step_rad, tcp_step_m)
    if L is None:
        L = link_poses(Q)
    Q.setflags(write=False)
    L.setflags(write=False)
    return Q, L


def densify(qa: np.ndarray, qb: np.ndarray, joint_step_rad: float, tcp_step_m: float) -> np.ndarray:
    """Samples (M, 6) [rad] of the straight leg qa -> qb, ends included (M >= 2)."""
    return dense_leg(qa, qb, joint_step_rad, tcp_step_m)[0]


def route_samples(waypoints: list[np.ndarray], joint_step_rad: float, tcp_step_m: float) -> np.ndarray:
    """Dense samples of the polyline through ``waypoints`` (each (6,)), junctions not repeated."""
    legs = [densify(a, b, joint_step_rad, tcp_step_m) for a, b in itertools.pairwise(waypoints)]
    return np.vstack([legs[0], *(leg[1:] for leg in legs[1:])])


def leg_cost(qa: np.ndarray, qb: np.ndarray) -> float:
    """Joint travel sum |dq| [rad] of a straight leg (the paper's phi_s when qa is the waiting posture)."""
    return float(np.abs(np.asarray(qb, dtype=float) - np.asarray(qa, dtype=float)).sum())


def route_cost(waypoints: list[np.ndarray] | np.ndarray) -> float:
    """Total joint travel [rad] of a polyline route (the legs' ``leg_cost`` summed in order, in one pass)."""
    Q = np.asarray(waypoints, dtype=float).reshape(-1, 6)
    return float(sum(np.abs(np.diff(Q, axis=0)).sum(axis=1).tolist()))
