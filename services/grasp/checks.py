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
from common.collision.primitives import WALL_NAMES, bin_walls, points_in_primitive

__all__ = ["hand_at", "in_walls", "part_corners", "swept_hand", "table_clearance"]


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


def in_walls(model, T_base_object: np.ndarray, box, floor_z_m: float, inset_m: float = 0.003,
             spacing_m: float = 0.005) -> tuple[float, str]:
    """The share of the fitted part's volume (a grid ``spacing_m`` apart over its box, the points inside
    it) that lies inside the bin's walls shrunk by ``inset_m`` (a part resting against a wall, its fit off
    by a millimetre or two, is not in it), and the wall holding most of it ('' when none; ``box``: a
    ``BoxSpec`` or None). A real part cannot be in a wall: a fit that is is the recognition's, to the
    wall's top and faces."""
    if box is None:
        return 0.0, ""
    h = np.asarray(model.half_extents_m, dtype=float)
    axes = [np.arange(-hi, hi + 1e-9, spacing_m) + (hi % spacing_m) / 2 for hi in h]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[model.contains(grid)]
    if not len(grid):
        return 0.0, ""
    pts = grid @ T_base_object[:3, :3].T + T_base_object[:3, 3]
    walls = bin_walls((box.center_xy_m[0], box.center_xy_m[1], 0.0), box.inner_size_xy_m[0],
                      box.inner_size_xy_m[1], box.wall_height_m, box.wall_thickness_m, floor_z_m)
    side = {v: k for k, v in WALL_NAMES.items()}
    keep = {WALL_NAMES[w] for w in box.walls}
    best, name = 0.0, ""
    for w in walls:
        if w.name not in keep:
            continue
        share = float(points_in_primitive(pts, w.kind, w.size, w.T_base_obstacle, -inset_m).mean())
        if share > best:
            best, name = share, f"{side[w.name]} wall"
    return best, name
