"""The lift's way out of a contact that the fitted poses already show at the grasp.

Two parts that touch in the bin are two fitted poses a few millimetres apart or a few millimetres into each
other (each fit is within its e of the truth, the threshold 10 mm): the held part, shrunk by
``held_shrink_m``, can still overlap a fitted neighbour where the real parts only touch, and every lift is
then "blocked 0 m along". Seen on piles of L-angles and brackets, whose legs lie on each other: 11 of 12
failed picks of one L-angle bench.

So the contacts the held part has at the grasp itself, with fitted objects only (never the table, a wall, the
cloud or the robot), are allowed while the lift moves it out of them, for its first ``escape_m`` of travel;
beyond that the whole check applies again, every pair. A part held under another, or hooked into it, is still
in it there and is refused as before; one that only touched comes free.
"""

from __future__ import annotations

import numpy as np

from services.path.checker import describe
from services.path.config import PathConfig
from services.path.pick import PlannedSegment, Refusal
from services.path.robot_parts import link_poses

__all__ = ["escape_check", "initial_contacts"]

MAX_CONTACTS = 6  # fitted neighbours the held part may touch at the grasp and still be lifted out


def initial_contacts(held, q_grasp: np.ndarray, held_name: str, objects: set[str], rebuild
                     ) -> tuple[tuple[str, str], ...] | None:
    """The (held part, object) pairs that collide at ``q_grasp`` with checker ``held`` (the hand closed on the
    part); ``rebuild(pairs)`` gives the checker without those pairs. None when something else collides there
    (the robot, the table, a wall, the cloud) or more than ``MAX_CONTACTS`` objects do: nothing to escape."""
    pairs: list[tuple[str, str]] = []
    checker = held
    for _ in range(MAX_CONTACTS + 1):
        result = checker.check(q_grasp)
        if not result.collides:
            return tuple(pairs)
        new = {(h.part, h.other) for h in result.hits}
        if any(p != held_name or o not in objects for p, o in new) or len(pairs) >= MAX_CONTACTS:
            return None
        pairs += sorted(new - set(pairs))
        checker = rebuild(tuple(pairs))
    return None


def escape_check(lift: PlannedSegment, held, cfg: PathConfig) -> Refusal | None:
    """Check the lift planned with the contacts allowed against every pair from ``cfg.escape_m`` of travel
    on (the flange's displacement from the grasp [m]); a Refusal naming the hit, or None when it is free."""
    Q = np.concatenate([np.asarray(p, dtype=float) for p in lift.polylines])
    flange = link_poses(Q)[:, 7, :3, 3]
    beyond = np.linalg.norm(flange - flange[0], axis=1) >= cfg.escape_m
    if not beyond.any():
        return Refusal("lift", f"the lift is shorter than the escape distance ({cfg.escape_m * 1e3:.0f} mm)")
    batch = held.check_many(Q[beyond])
    if not batch.collides:
        return None
    return Refusal("lift", f"still in a neighbour {cfg.escape_m * 1e3:.0f} mm into the lift: {describe(batch.result)}")
