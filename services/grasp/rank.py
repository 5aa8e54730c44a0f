"""Ranking: the paper's "closest point to the robot in its operating range", phi_s as tie-break.

``closest``: the horizontal distance of the TCP from the vertical through ``robot_point_m``, in tie groups
of ``tie_m`` (candidates on one axis point, differing only in orientation, tie), then phi_s [rad]. A tie
group starts at the nearest candidate not yet grouped and takes every one within ``tie_m`` of it, so no
fixed bin edge splits candidates a hair apart (backed-off TCPs move by micrometres). Within a tie group the
configured pattern ranks order first (``ReachConfig.pattern_rank``), then phi_s.
``phi_s``: least joint motion from the waiting posture, then distance. Lengths [m].
"""

from __future__ import annotations

import numpy as np

__all__ = ["distance_bins", "distances", "order"]


def distances(p: np.ndarray, robot_point_m: tuple[float, float, float]) -> np.ndarray:
    """Horizontal distance (N,) [m] of the TCP positions ``p`` (N, 3) from the robot."""
    d = p[:, :2] - np.asarray(robot_point_m[:2], dtype=float)
    return np.hypot(d[:, 0], d[:, 1])


def distance_bins(dist: np.ndarray, tie_m: float) -> np.ndarray:
    """Tie group (N,) of each distance [m]: 0 for the nearest group, counting up (see the module doc)."""
    order = np.argsort(dist, kind="stable")
    groups = np.zeros(len(dist), dtype=np.int64)
    g, start = -1, -np.inf
    for i, d in zip(order.tolist(), dist[order].tolist(), strict=True):
        if d > start + tie_m:
            g, start = g + 1, d
        groups[i] = g
    return groups


def order(dist: np.ndarray, phi: np.ndarray, ranking: str, tie_m: float, tie_break: np.ndarray) -> np.ndarray:
    """Indices best first. ``tie_break`` (N,) orders what is still equal (lower first)."""
    if ranking == "phi_s":
        return np.lexsort((tie_break, dist, phi))
    return np.lexsort((tie_break, phi, distance_bins(dist, tie_m)))
