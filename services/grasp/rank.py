"""Ranking: the paper's "closest point to the robot in its operating range", phi_s as tie-break.

``closest``: the horizontal distance of the TCP from the vertical through ``robot_point_m``, in tie groups
of ``tie_m`` (candidates on one axis point, differing only in orientation, tie), then phi_s [rad]. A tie
group starts at the nearest candidate not yet grouped and takes every one within ``tie_m`` of it, so no
fixed bin edge splits candidates a hair apart (backed-off TCPs move by micrometres). Within a tie group the
configured pattern ranks order first (``ReachConfig.pattern_rank``), then phi_s.
``phi_s``: least joint motion from the waiting posture, then distance.
A grasp of a mesh part's grasp set ('antipodal') ranks as if (1 - its quality) x ``quality_weight_m``
farther, and the better first within a tie group (``rank_candidates``). Lengths [m].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.messages.grasp import PATTERN_NAMES
from services.grasp.config import ReachConfig
from services.grasp.patterns import Candidates

__all__ = ["Ranked", "chunks", "distance_bins", "distances", "order", "rank_candidates"]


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


def chunks(order: np.ndarray, bins: np.ndarray, size: int) -> list[np.ndarray]:
    """Consecutive slices of ``order`` of at least ``size``, each ending on a bin boundary."""
    out, a = [], 0
    while a < len(order):
        b = min(a + size, len(order))
        while b < len(order) and bins[order[b]] == bins[order[b - 1]]:
            b += 1
        out.append(order[a:b])
        a = b
    return out


class Ranked(NamedTuple):
    """The survivors of the cheap checks in the order they are checked (chunks), and the rank keys."""

    chunks: list[np.ndarray]
    dist: np.ndarray
    group: np.ndarray
    tie: np.ndarray


def rank_candidates(cands: Candidates, alive: np.ndarray, shallow: np.ndarray, rank_p: np.ndarray,
                    rcfg: ReachConfig, by_rank: bool) -> Ranked:
    """The paper's ranking of the ``alive`` candidates: the grasp closest to the robot (distance bins of
    ``tie_m``, from the TCPs ``rank_p`` (N, 3)), the preferred patterns first within a bin, small turns
    first; the shallow copies after every full-depth grasp; a grasp of the part's grasp set ranked by its
    quality too (see the module doc). ``by_rank``: in chunks of ``rcfg.chunk`` ending on bin boundaries."""
    dist = distances(rank_p, rcfg.robot_point_m)
    anti = cands.pattern == PATTERN_NAMES.index("antipodal")
    far = np.where(anti, dist + (1.0 - cands.quality) * rcfg.quality_weight_m, dist)
    bins = np.zeros(len(dist), dtype=np.int64)
    bins[alive] = distance_bins(far[alive], rcfg.tie_m)
    tie = cands.pattern * 10.0 + np.abs(cands.angle)  # the paper's pattern order, then small turns first
    tie = np.where(anti, tie + (1.0 - cands.quality), tie)
    prank = np.array([rcfg.pattern_rank.get(p, 0) for p in PATTERN_NAMES])[cands.pattern]
    group = shallow * (10 * (int(bins.max(initial=0)) + 1)) + bins * 10 + prank
    surv = np.flatnonzero(alive)
    order = surv[np.lexsort((tie[surv], bins[surv], shallow[surv]))]
    return Ranked(chunks(order, bins, rcfg.chunk) if by_rank else [order], dist, group, tie)
