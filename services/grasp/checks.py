"""The hand's geometry for the checks, batched over candidates: the hand at an opening, the volume its
straight approach from the pre-grasp sweeps, and its clearance above the table.

The hand's parts are boxes aligned with Sigma_E and the approach is a translation along Z_E, one of their
own axes, so the volume a part sweeps from the pre-grasp to the grasp is exactly the same box stretched by
the approach length toward -Z_E (``swept_hand``, shared with the path planner in
``common.collision.hand_cloud``): the swept check is exact, with no sampling along the way.
The region between the fingers keeps its grasp-time size (a point there at the end is the target's; one that
passes between the fingers on the way lies in the palm's final box, and fails the grasp check already).
Lengths [m].
"""

from __future__ import annotations

import numpy as np

from common.collision.hand_check import HandModel
from common.collision.hand_cloud import hand_at, swept_hand

__all__ = ["hand_at", "part_corners", "swept_hand", "table_clearance"]


def part_corners(hand: HandModel) -> np.ndarray:
    """The 8 corners of each part, (K, 8, 3) in the TCP frame [m]."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return hand.centres[:, None, :] + signs[None] * hand.halves[:, None, :]


def table_clearance(T: np.ndarray, hand: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """Lowest point of the hand at poses ``T`` (N, 4, 4): (z (N,) [m], index of the lowest part (N,))."""
    c = part_corners(hand).reshape(-1, 3)  # (K*8, 3)
    z = np.einsum("nj,kj->nk", T[:, 2, :3], c) + T[:, 2, 3:4]  # (N, K*8)
    z = z.reshape(len(T), len(hand.names), 8).min(axis=2)
    return z.min(axis=1), z.argmin(axis=1)
