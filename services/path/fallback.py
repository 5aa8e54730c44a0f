"""The sampling fallback: OMPL RRTConnect in joint space with the planner's own checker, under a time bound.

States are checked with the planner's ``Checker``: its C++ ``predicate()`` of the same world when it has
one (``services.path.pin_checker``), else ``check_many`` of one state. OMPL's motion checks run at an L2
joint resolution of ``joint_step_rad / 2`` [rad]. RRTConnect gets 80 % of the time bound; the path is then
shortcut greedily with the route checker itself (``densify`` + ``check_many`` of each straight leg) in what
is left but a 50 ms reserve, so every leg of an OMPL route is checked exactly like the paper's direct and
sub-target routes.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from common.robot import Q_LOWER, Q_UPPER
from services.path.checker import Checker, describe
from services.path.routes import Route
from services.path.segments import densify, route_cost

__all__ = ["FallbackResult", "rrt_connect"]


_SOLVE_SHARE = 0.8  # of the time bound for RRTConnect itself; the rest shortcuts and re-checks the path
_RESERVE_S = 0.05  # [s] kept for the dense re-check


class FallbackResult(NamedTuple):
    """``route`` (None if none in time), ``reason`` when none, ``elapsed_s`` [s], ``n_checked``."""

    route: Route | None
    reason: str
    elapsed_s: float
    n_checked: int


def _shortcut(wps: list[np.ndarray], checker: Checker, deadline: float, joint_step_rad: float,
              tcp_step_m: float) -> tuple[list[np.ndarray], list[np.ndarray] | None, int, str]:
    """Greedy shortcutting with the dense route check itself: from each kept waypoint, the farthest later
    one joined by a free straight leg (tried while time is left before ``deadline``, else the next one).
    Returns (waypoints, dense legs or None if an RRT edge fails the dense check, configurations checked,
    the failure)."""
    out, legs, n, i = [wps[0]], [], 0, 0
    while i < len(wps) - 1:
        for j in range(len(wps) - 1, i, -1):
            if j > i + 1 and time.perf_counter() > deadline:
                continue  # out of time: the RRT's own next edge
            Q = densify(wps[i], wps[j], joint_step_rad, tcp_step_m)
            res = checker.check_many(Q)
            n += res.n_checked
            if not res.collides:
                out.append(wps[j])
                legs.append(Q)
                i = j
                break
            if j == i + 1:
                return out, None, n, describe(res.result)
    return out, legs, n, ""


def _quiet() -> None:
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)


def rrt_connect(start: np.ndarray, goal: np.ndarray, checker: Checker, time_s: float, seed: int,
                joint_step_rad: float, tcp_step_m: float, simplify: bool = True,
                lower: np.ndarray = Q_LOWER, upper: np.ndarray = Q_UPPER) -> FallbackResult:
    """A free joint path start -> goal (6,) [rad] by RRTConnect within ``time_s`` [s] in total."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    t0 = time.perf_counter()
    _quiet()
    ou.RNG.setSeed(int(seed) + 1)
    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    for j in range(6):
        bounds.setLow(j, float(lower[j]))
        bounds.setHigh(j, float(upper[j]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    counter = [0]
    buf = np.zeros(6)
    fast = checker.predicate() if hasattr(checker, "predicate") else None

    def valid(state) -> bool:
        counter[0] += 1
        for j in range(6):
            buf[j] = state[j]
        if fast is not None:
            return not fast(buf)
        return not checker.check_many(buf[None]).collides  # stops at the first contact

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    # motions checked every joint_step_rad / 2 (L2): the dense re-check's TCP bound is then rarely violated
    si.setStateValidityCheckingResolution(0.5 * joint_step_rad / space.getMaximumExtent())
    s, g = space.allocState(), space.allocState()
    for j in range(6):
        s[j], g[j] = float(start[j]), float(goal[j])
    ss.setStartAndGoalStates(s, g)
    ss.setPlanner(og.RRTConnect(si))
    status = ss.solve(max(1e-3, _SOLVE_SHARE * time_s - (time.perf_counter() - t0)))
    if not ss.haveExactSolutionPath():
        return FallbackResult(None, f"RRTConnect found no path in {time_s:g} s ({status})",
                              time.perf_counter() - t0, counter[0])
    path = ss.getSolutionPath()
    wps = [np.array([path.getState(i)[j] for j in range(6)]) for i in range(path.getStateCount())]
    wps[0], wps[-1] = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    deadline = t0 + time_s - _RESERVE_S if simplify else t0
    wps, legs, n, why = _shortcut(wps, checker, deadline, joint_step_rad, tcp_step_m)
    n += counter[0]
    if legs is None:
        return FallbackResult(None, f"RRTConnect path fails the dense re-check: {why}", time.perf_counter() - t0, n)
    samples = np.vstack([legs[0], *(leg[1:] for leg in legs[1:])])
    route = Route("ompl", (), wps, samples, route_cost(wps), legs)
    return FallbackResult(route, "", time.perf_counter() - t0, n)
