"""Validation and resolution of a path request: what the planner can trust before it starts.

Every problem becomes an ``InputProblem`` (a reason naming the bad value and the valid range), which the
core answers with ``ok=False``: joint vectors outside the limits, a cloud with non-finite points, unknown or
duplicate objects, a target that is not among them, sub-targets outside the limits or unreachable, an
unreachable place pose. TCP-pose sub-targets and the place pose are solved with all 8 IK branches; a
sub-target takes the branch of least phi_s from the waiting posture, the place keeps every usable branch in
phi_s order (the route to it decides).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from common.ik import ik_tcp
from common.messages.path import PathRequest, SubTarget
from common.parts import Catalogue, load_catalogue
from common.phi_s import select_min_phi_s
from common.robot import JOINT_NAMES, Q_LOWER, Q_UPPER
from services.path.routes import Via

__all__ = ["InputProblem", "Resolved", "default_catalogue", "ik_branches", "limits_problem", "resolve"]


class InputProblem(Exception):
    """A request the planner refuses, with the reason (answered as ``ok=False``, never raised to the bus)."""


class Resolved(NamedTuple):
    """The request made concrete: configurations (6,) [rad], sub-targets as joint configurations, the place
    pose (4, 4) and its usable IK branches [(branch, q)] in phi_s order."""

    q_current: np.ndarray
    q_wait: np.ndarray
    vias: list[Via]
    T_place: np.ndarray
    places: list[tuple[int, np.ndarray]]


@lru_cache(maxsize=4)
def default_catalogue(path: str | None = None) -> Catalogue:
    """The object catalogue (cached per file)."""
    return load_catalogue(path)


def limits_problem(q: np.ndarray, name: str) -> str:
    """'' if ``q`` (6,) is within the joint limits, else the reason naming the joint and its range."""
    bad = np.flatnonzero((q < Q_LOWER) | (q > Q_UPPER))
    if len(bad) == 0:
        return ""
    j = int(bad[0])
    return (f"{name}[{j}] ({JOINT_NAMES[j]}) = {q[j]:.4f} rad is outside the joint limits "
            f"[{Q_LOWER[j]:.4f}, {Q_UPPER[j]:.4f}]")


def ik_branches(T: np.ndarray, q_wait: np.ndarray) -> list[tuple[int, np.ndarray, float]]:
    """Usable IK branches of TCP pose ``T`` (4, 4): [(branch, q (6,), phi_s)] in phi_s order."""
    return [(b, q.copy(), phi) for b, q, phi in _ik_branches(tuple(np.asarray(T, dtype=float).ravel()),
                                                              tuple(np.asarray(q_wait, dtype=float)))]


@lru_cache(maxsize=256)
def _ik_branches(T_flat: tuple[float, ...], q_wait: tuple[float, ...]) -> tuple[tuple[int, np.ndarray, float], ...]:
    """Cached: sub-targets and the place pose repeat from request to request."""
    T, q_wait = np.array(T_flat).reshape(4, 4), np.array(q_wait)
    sel = select_min_phi_s(ik_tcp(T[None]), q_wait)
    phi = sel.phi_all[0]
    return tuple((int(b), sel.q_all[0, b].copy(), float(phi[b])) for b in np.argsort(phi, kind="stable")
                 if np.isfinite(phi[b]))


def _via(st: SubTarget, q_wait: np.ndarray) -> Via:
    """The sub-target as a joint configuration (cached by value: the configured sub-targets repeat from
    request to request)."""
    pose = None if st.T_base_tcp is None else (st.T_base_tcp.position_m, st.T_base_tcp.quat_wxyz)
    key = (st.name, st.q_rad, pose, tuple(np.asarray(q_wait, dtype=float).tolist()))
    got = _VIAS.get(key)
    if got is None:  # a problem raises before anything is cached
        got = _solve_via(st, np.asarray(q_wait, dtype=float))
        if len(_VIAS) >= 64:
            _VIAS.clear()
        _VIAS[key] = got
    return Via(got.name, got.q.copy())


_VIAS: dict[tuple, Via] = {}


def _solve_via(st: SubTarget, q_wait: np.ndarray) -> Via:
    if st.q_rad is not None:
        q = np.asarray(st.q_rad, dtype=float)
        why = limits_problem(q, f"sub-target '{st.name}' q_rad")
        if why:
            raise InputProblem(why)
        return Via(st.name, q)
    branches = ik_branches(st.T_base_tcp.to_matrix(), q_wait)
    if not branches:
        raise InputProblem(f"sub-target '{st.name}' TCP pose {list(st.T_base_tcp.position_m)} m is "
                           "unreachable: no IK branch within the joint limits")
    return Via(st.name, branches[0][1])


def resolve(req: PathRequest, sub_targets: tuple[SubTarget, ...] | list[SubTarget], T_place: np.ndarray,
            q_wait: np.ndarray, catalogue: Catalogue) -> Resolved:
    """Check the request and resolve sub-targets and the place pose; raise ``InputProblem``."""
    q_cur = np.asarray(req.q_current_rad, dtype=float)
    for q, name in ((q_cur, "q_current_rad"), (q_wait, "q_wait_rad")):
        why = limits_problem(q, name)
        if why:
            raise InputProblem(why)
    cloud = np.asarray(req.cloud)
    if not np.isfinite(cloud).all():  # one pass; the row only when something is wrong
        i = int(np.flatnonzero(~np.isfinite(cloud).all(axis=1))[0])
        raise InputProblem(f"cloud[{i}] is not finite: {cloud[i].tolist()}")
    ids = [o.object_id for o in req.objects]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise InputProblem(f"duplicate object ids {dup}")
    if req.target_id not in ids:
        raise InputProblem(f"target_id '{req.target_id}' is not among the objects: {ids}")
    unknown = sorted({o.model_id for o in req.objects if o.model_id not in catalogue})
    if unknown:
        raise InputProblem(f"unknown model ids {unknown}; known: {catalogue.ids}")
    names = [s.name for s in sub_targets]
    if len(set(names)) != len(names):
        raise InputProblem(f"duplicate sub-target names in {names}")
    vias = [_via(s, q_wait) for s in sub_targets]
    places = [(b, q) for b, q, _ in ik_branches(T_place, q_wait)]
    if not places:
        raise InputProblem(f"place pose {T_place[:3, 3].round(4).tolist()} m is unreachable: no IK branch "
                           "within the joint limits")
    return Resolved(q_cur, q_wait, vias, T_place, places)
