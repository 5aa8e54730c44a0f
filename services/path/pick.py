"""One pick-and-place plan for one grasp and one IK branch, segment by segment (untimed).

waiting -> [sub-target] -> pre-grasp (route, transit context) -> approach (straight line, approach context)
-> close -> lift (straight line back along the approach axis, held context) -> [sub-target] -> place (route,
held context) -> open -> retreat (straight up the hand's Z_E, free context) -> waiting (route, free context).
Each route is the paper's direct / sub-target search, then (when allowed and budget is left) the OMPL
fallback. Angles [rad], lengths [m].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from services.path.cartesian import static_line, straight_line
from services.path.checker import Checker, describe
from services.path.config import PathConfig
from services.path.fallback import rrt_connect
from services.path.routes import Via, search_route
from services.path.segments import route_cost

__all__ = ["Budget", "PlannedSegment", "Refusal", "line_segment", "plan_route_segment"]


class PlannedSegment(NamedTuple):
    """An untimed segment: ``polylines`` each timed rest to rest (a dwell has none and ``dwell_s``)."""

    name: str
    planner: str
    via: tuple[str, ...]
    polylines: list[np.ndarray]
    branch: int = -1
    phi_s_rad: float = 0.0
    cost_rad: float = 0.0
    n_checked: int = 0
    dwell_s: float = 0.0
    blocked: tuple[str, ...] = ()
    checker: Checker | None = None  # the context it was checked in (a blend at its ends is checked by it too)


class Refusal(NamedTuple):
    """Why a segment could not be planned: ``stage`` (the segment name) and ``reason``."""

    stage: str
    reason: str
    n_checked: int = 0


class Budget:
    """The fallback's time left in this request [s] (shared by every route that needs it)."""

    def __init__(self, total_s: float, enabled: bool):
        self.left_s, self.enabled, self.used_s, self.calls = total_s, enabled, 0.0, 0

    def take(self, spent_s: float) -> None:
        self.left_s -= spent_s
        self.used_s += spent_s
        self.calls += 1


def line_segment(name: str, q_start: np.ndarray, T_start: np.ndarray, direction: np.ndarray, distance_m: float,
                 checker: Checker, cfg: PathConfig, branch: int = -1,
                 q_wait: np.ndarray | None = None, static: bool = False) -> PlannedSegment | Refusal:
    """A straight TCP line from ``q_start`` (at ``T_start``) along ``direction``, checked densely;
    ``static``: the line repeats from request to request (the retreat from the place): its joint path
    and link poses are cached (``cartesian.static_line``), its check never."""
    links = None
    if static:
        line, links = static_line(q_start, T_start, direction, distance_m, cfg.cartesian_step_m,
                                  cfg.max_ik_jump_rad, branch)
    else:
        line = straight_line(q_start, T_start, direction, distance_m, cfg.cartesian_step_m, cfg.max_ik_jump_rad,
                             branch)
    if not line.ok:
        return Refusal(name, line.reason)
    res = (checker.check_many(line.q, links=links) if links is not None and getattr(checker, "takes_links", False)
           else checker.check_many(line.q))
    if res.collides:
        frac = res.index / max(1, len(line.q) - 1)
        return Refusal(name, f"blocked {frac * distance_m:.3f} m along: {describe(res.result)}", res.n_checked)
    phi = float(np.abs(line.q[-1] - q_wait).sum()) if q_wait is not None else 0.0
    return PlannedSegment(name, "cartesian", (), [line.q], branch, phi, route_cost(line.q), res.n_checked,
                          checker=checker)


def plan_route_segment(name: str, start: np.ndarray, goal: np.ndarray, checker: Checker, vias: list[Via],
                       cfg: PathConfig, budget: Budget, branch: int = -1,
                       q_wait: np.ndarray | None = None,
                       static: tuple[bool, bool] = (False, False)) -> PlannedSegment | Refusal:
    """Direct, else via sub-targets (each, pairs), else OMPL RRTConnect while the budget lasts; ``static``:
    whether the start / goal repeat from request to request (``routes.search_route``)."""
    phi = float(np.abs(np.asarray(goal) - q_wait).sum()) if q_wait is not None else 0.0
    found = search_route(start, goal, checker, vias, cfg.joint_step_rad, cfg.tcp_step_m, cfg.use_sub_target_pairs,
                         static=static)
    n = found.n_checked
    route = found.route
    reason = "; ".join(f"{label}: {why}" for label, why in found.blocked[:3])
    ends = checker.check_many(np.stack([start, goal])) if route is None else None
    if ends is not None and ends.collides:  # no planner can help: say so, spend nothing
        which = "start" if ends.index == 0 else "goal"
        return Refusal(name, f"the {which} configuration collides: {describe(ends.result)}", n)
    if route is None and budget.enabled and budget.left_s > 0.01:
        fb = rrt_connect(start, goal, checker, min(cfg.fallback_time_s, budget.left_s), cfg.fallback_seed,
                         cfg.joint_step_rad, cfg.tcp_step_m)
        budget.take(fb.elapsed_s)
        n += fb.n_checked
        route = fb.route
        reason += f"; fallback: {fb.reason}"
    if route is None:
        return Refusal(name, f"no free route ({len(found.blocked)} blocked): {reason}", n)
    blocked = tuple(f"{label}: {why}" for label, why in found.blocked)
    return PlannedSegment(name, route.planner, route.via, list(route.legs), branch, phi, route.cost_rad, n,
                          0.0, blocked, checker)
