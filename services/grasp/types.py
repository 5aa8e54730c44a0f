"""The grasp search's value types: its input (``Target``), an accepted grasp, a rejected candidate, and the
result, shared by the search (``search``), its expensive end (``select``) and the reply (``core``)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.messages.sim import BoxSpec
from common.parts import ObjectModel
from services.grasp.patterns import Candidates

__all__ = ["Accepted", "Reject", "SearchResult", "Target"]


class Target(NamedTuple):
    """What the search needs: the target, the other fitted objects (id, model, T), cloud, bin, table."""

    object_id: str
    model: ObjectModel
    T_base_object: np.ndarray
    others: list[tuple[str, ObjectModel, np.ndarray]]
    cloud: np.ndarray
    bin: BoxSpec | None
    table_z_m: float


class Reject(NamedTuple):
    """One rejected candidate: index, reason, detail, point count, other object / wall."""

    candidate: int
    reason: str
    detail: str
    count: int = 0
    other: str = ""


class SearchResult(NamedTuple):
    """The candidates, the accepted grasps best first, the rejections, and stage timings [s]."""

    cands: Candidates
    backoff: np.ndarray
    width: np.ndarray
    opening: np.ndarray
    accepted: list[Accepted]
    rejects: list[Reject]
    n_unchecked: int
    n_points_used: int
    timings: dict[str, float]



class Accepted(NamedTuple):
    """An accepted grasp: candidate index, IK branch, q / q_pre (6,) [rad], phi_s [rad], distance [m]."""

    candidate: int
    branch: int
    q: np.ndarray
    q_pre: np.ndarray
    phi_s: float
    distance_m: float
