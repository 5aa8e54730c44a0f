"""Re-scan only what changed (services.cell.rescan): the region around the pick and where the new sweep
disagrees, the kept cloud updated there and nowhere else."""

from __future__ import annotations

import numpy as np

from common.messages.recognition import Scan
from common.parts import CylinderModel
from services.cell.rescan import cell_boxes, changed_cells, merge_views, part_points

CELL = 0.02


def _patch(x: float, y: float, z: float, n: int = 400, half: float = 0.03, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(x - half, x + half, n), rng.uniform(y - half, y + half, n), np.full(n, z)])


def _cells_of(xy) -> set:
    return {tuple(c) for c in np.floor(np.asarray(xy) / CELL).astype(int).reshape(-1, 2)}


def test_the_pick_and_a_part_that_moved_are_changed_and_the_rest_is_not():
    still, picked, moved_from = _patch(0.45, 0.10, 0.06), _patch(0.60, -0.05, 0.09), _patch(0.40, -0.12, 0.06)
    old = np.vstack([still, picked, moved_from])
    moved_to = _patch(0.40, -0.16, 0.05, seed=1)  # slid 4 cm and a little lower
    new = np.vstack([still + np.random.default_rng(2).normal(0, 0.002, still.shape), moved_to,
                     _patch(0.60, -0.05, 0.0, seed=3)])  # the table where the picked part lay
    ch = changed_cells(old, new, [np.array([0.60, -0.05])], radius_m=0.08, tol_m=0.012)
    cells, search = {tuple(c) for c in ch.cells}, {tuple(c) for c in ch.search}
    assert _cells_of([0.40, -0.17]) <= cells  # where the part slid to: changed
    assert _cells_of([0.60, -0.05]) <= search and _cells_of([0.60, 0.02]) <= search  # searched where it lay
    assert not (_cells_of([0.60, 0.02]) & cells)  # but nothing new seen there: the kept cloud keeps it
    assert not (_cells_of([0.45, 0.10]) & search)  # the part that did not move: neither
    assert cells <= search and ch.n_disagreeing > 0


def test_the_swept_view_is_replaced_and_the_others_lose_only_the_changed_cells():
    a, b = _patch(0.45, 0.10, 0.06), _patch(0.60, -0.05, 0.09)
    both = np.vstack([a, b])
    views = {"up": Scan(points=both, origins=np.zeros((len(both), 3))),
             "front": Scan(points=both, origins=np.full((len(both), 3), 2.0))}
    new_b = _patch(0.60, -0.05, 0.0, seed=4)  # b picked: the table under it
    new = Scan(points=np.vstack([a, new_b]), origins=np.ones((len(a) + len(new_b), 3)))
    cells = changed_cells(views["up"].points, new.points, [np.array([0.60, -0.05])], 0.06, 0.012).cells
    model = CylinderModel(radius_m=0.04, length_m=0.08)  # b as a part at its place (stands on its end)
    T_b = np.eye(4)
    T_b[:3, 3] = (0.60, -0.05, 0.09)
    merged = merge_views(views, "up", new, cells, drop=lambda p: part_points(p, model, T_b, 0.01))
    assert set(merged) == {"up", "front"} and merged["up"] is new
    front = np.asarray(merged["front"].points)
    assert len(front) == len(a)  # front keeps a (unchanged), loses b (changed)
    assert np.asarray(merged["front"].origins).max() == 2.0  # its points keep their sensor origins


def test_the_changed_cells_are_handed_on_as_one_box_a_connected_group():
    cells = np.array([[10, 10], [11, 10], [11, 11], [30, 5]])
    boxes = cell_boxes(cells, 0.0, 0.4)
    assert len(boxes) == 2
    (lo, hi), (lo2, _) = sorted(boxes)
    np.testing.assert_allclose(lo, (0.20, 0.20, 0.0))
    np.testing.assert_allclose(hi, (0.24, 0.24, 0.4))
    np.testing.assert_allclose(lo2, (0.60, 0.10, 0.0))
    assert cell_boxes(np.zeros((0, 2), int), 0.0, 0.4) == []
