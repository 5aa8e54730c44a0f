"""Cycle time (pure): robot time by phase from the hardware's replies, the compute the arm waited for, and the
figures a cell is bought by (cycle time per pick, picks per hour).

A pick's cycle is every cycle since the previous pick (a cycle that picked nothing charges its robot time and
its compute to the next pick). Robot time is the hardware's clock (``ExecuteReply.duration_s``,
``ScanReply.duration_s``): each executed part is divided into phases at its plan's segment times, the last
phase of a part taking what the hardware spent past the plan (its settling). Compute is the recognition,
grasp and path wall time; what of it is not hidden behind a motion is waited for.
"""

from __future__ import annotations

import numpy as np

from common.messages.cell import ROBOT_PHASES, CycleTimes

__all__ = ["CycleClock", "cycle_figures", "per_pick"]


class CycleClock:
    """The current cycle's robot time by phase [s] and compute [s]."""

    def __init__(self) -> None:
        self.robot = dict.fromkeys(ROBOT_PHASES, 0.0)
        self.compute_s = 0.0
        self.hidden_s = 0.0  # compute that ran while the arm moved

    def add(self, duration_s: float, phases: list[tuple[str, float]]) -> None:
        """Robot time ``duration_s`` [s] of one executed part, divided over ``phases`` [(phase, planned s)]:
        each its planned time, the last the rest (at least 0)."""
        left = float(duration_s)
        for i, (phase, planned) in enumerate(phases):
            share = left if i == len(phases) - 1 else min(max(planned, 0.0), left)
            self.robot[phase] += share
            left -= share

    def close(self, cycle: int, picked: bool) -> CycleTimes:
        """The cycle's record; the clock starts over."""
        wait = max(self.compute_s - self.hidden_s, 0.0)
        out = CycleTimes(cycle=cycle, **{f"{k}_s": v for k, v in self.robot.items()}, compute_s=self.compute_s,
                         compute_wait_s=wait, picked=picked)
        self.__init__()
        return out


def per_pick(cycles: list[CycleTimes]) -> list[CycleTimes]:
    """One entry a pick: the cycles since the previous pick summed (a cycle without a pick is charged to the
    next one; cycles after the last pick are left out)."""
    out, acc = [], None
    for c in cycles:
        if acc is None:
            acc = c
        else:
            acc = CycleTimes(cycle=c.cycle, picked=c.picked, **{
                k: getattr(acc, k) + getattr(c, k) for k in CycleTimes.model_fields if k not in ("cycle", "picked")})
        if c.picked:
            out.append(acc)
            acc = None
    return out


def _stats(a: list[float]) -> dict:
    return {"median": float(np.median(a)) if a else float("nan"),
            "p90": float(np.percentile(a, 90)) if a else float("nan")}


def cycle_figures(sessions: list[list[CycleTimes]]) -> dict:
    """cycle_s {median, p90} per pick, picks_per_hour (picks over all the sessions' time, failed cycles
    included), per-phase medians per pick [s], compute per pick (waited for and in all) {median, p90}."""
    picks = [p for cycles in sessions for p in per_pick(cycles)]
    total = sum(c.total_s for cycles in sessions for c in cycles)
    return {
        "cycle_s": _stats([p.total_s for p in picks]),
        "picks_per_hour": 3600.0 * len(picks) / total if total > 0 else 0.0,
        "cycle_phase_median_s": {**{k: float(np.median([getattr(p, f"{k}_s") for p in picks])) if picks
                                    else float("nan") for k in ROBOT_PHASES},
                                 "compute_wait": float(np.median([p.compute_wait_s for p in picks]))
                                 if picks else float("nan")},
        "compute_wait_per_pick_s": _stats([p.compute_wait_s for p in picks]),
        "robot_s_total": float(sum(c.total_s - c.compute_wait_s for cycles in sessions for c in cycles)),
    }
