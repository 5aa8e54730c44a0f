"""The paper's route search (section 2.5, Fig. 11): the direct joint-space leg, else via the user's
sub-targets (each, then ordered pairs), keeping the collision-free route of least total cost.

Candidates are ranked by cost (joint travel sum |dq| [rad] over their legs) and checked cheapest first, so
the first free one is the least-cost free route. Each leg is checked densely once and cached: the legs
start -> v and v -> goal are shared by many candidates.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np

from services.path.checker import BatchCheck, Checker, describe
from services.path.segments import dense_leg, static_leg

__all__ = ["Route", "RouteSearch", "Via", "search_route"]


class Via(NamedTuple):
    """A sub-target resolved to a joint configuration ``q`` (6,) [rad]."""

    name: str
    q: np.ndarray


class Route(NamedTuple):
    """A free route: ``planner`` "direct" / "sub_target" / "ompl", the ``via`` names, ``waypoints`` (start,
    vias, goal; joint-space lines between them), ``samples`` (M, 6) checked densely, ``cost_rad``, and the
    dense samples of each leg (``legs``)."""

    planner: str
    via: tuple[str, ...]
    waypoints: list[np.ndarray]
    samples: np.ndarray
    cost_rad: float
    legs: list[np.ndarray]


class RouteSearch(NamedTuple):
    """The route found (None if every candidate is blocked), the first blocked reason of each candidate
    tried (``blocked``: (route label, description)), and the configurations checked."""

    route: Route | None
    blocked: list[tuple[str, str]]
    n_checked: int


def _label(via: tuple[str, ...]) -> str:
    return "direct" if not via else "via " + " + ".join(via)


def search_route(start: np.ndarray, goal: np.ndarray, checker: Checker, vias: list[Via],
                 joint_step_rad: float, tcp_step_m: float, use_pairs: bool = True,
                 max_candidates: int = 64, static: tuple[bool, bool] = (False, False)) -> RouteSearch:
    """Least-cost free route start -> [via [, via]] -> goal (configurations (6,) [rad]); ``static``: whether
    the start / the goal repeat from request to request (like the sub-targets): the samples of a leg
    between such ends are cached (``segments.static_leg``), their checks never."""
    nodes = {"<start>": np.asarray(start, dtype=float), "<goal>": np.asarray(goal, dtype=float)}
    nodes.update({v.name: np.asarray(v.q, dtype=float) for v in vias})
    cands: list[tuple[str, ...]] = [()]
    cands += [(v.name,) for v in vias]
    if use_pairs:
        cands += [(a.name, b.name) for a in vias for b in vias if a.name != b.name]
    names = list(nodes)
    Qn = np.stack([nodes[k] for k in names])
    leg = np.abs(Qn[:, None] - Qn[None]).sum(-1)  # (V, V) joint travel of every leg [rad]
    idx = {k: i for i, k in enumerate(names)}
    fixed = {k: True for k in names} | {"<start>": static[0], "<goal>": static[1]}
    keyed = []
    for via in cands:
        keys = ["<start>", *via, "<goal>"]
        cost = float(sum(leg[idx[a], idx[b]] for a, b in itertools.pairwise(keys)))
        keyed.append((cost, len(via), via, keys))
    keyed.sort(key=lambda c: (c[0], c[1]))
    legs: dict[tuple[str, str], tuple[np.ndarray, BatchCheck]] = {}
    takes_links = getattr(checker, "takes_links", False)  # reuses the legs' FK (``SceneChecker``)
    blocked: list[tuple[str, str]] = []
    n_checked = 0
    for cost, _, via, keys in keyed[:max_candidates]:
        free = True
        for a, b in itertools.pairwise(keys):
            if (a, b) not in legs:
                leg_of = static_leg if fixed[a] and fixed[b] else dense_leg
                Q, L = leg_of(nodes[a], nodes[b], joint_step_rad, tcp_step_m)
                res = checker.check_many(Q, links=L) if L is not None and takes_links else checker.check_many(Q)
                n_checked += res.n_checked
                legs[(a, b)] = (Q, res)
            Q, res = legs[(a, b)]
            if res.collides:
                frac = res.index / max(1, len(Q) - 1)
                blocked.append((_label(via), f"leg {a} -> {b} at {frac:.2f}: {describe(res.result)}"))
                free = False
                break
        if free:
            parts = [legs[(a, b)][0] for a, b in itertools.pairwise(keys)]
            samples = np.vstack([parts[0], *(p[1:] for p in parts[1:])])
            route = Route("sub_target" if via else "direct", via, [nodes[k] for k in keys], samples, cost, parts)
            return RouteSearch(route, blocked, n_checked)
    return RouteSearch(None, blocked, n_checked)
