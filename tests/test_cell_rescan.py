"""Re-scan only what changed (services.cell.rescan): the region around the pick and where the new sweep
disagrees, the kept cloud updated there and nowhere else."""

from __future__ import annotations

import numpy as np

from common.messages.recognition import Scan
from common.parts import CylinderModel
from services.cell.rescan import cell_boxes, changed_cells, lines_through, merge_views, part_points, region_box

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
    merged = merge_views(views, {"up": new}, cells, drop=lambda p: part_points(p, model, T_b, 0.01))
    assert set(merged) == {"up", "front"}
    up = np.asarray(merged["up"].points)
    assert (np.asarray(merged["up"].origins)[:, 0] == 1.0).sum() == len(new.points)  # every new point
    old_up = up[np.asarray(merged["up"].origins)[:, 0] == 0.0]
    assert len(old_up) and not (old_up[:, 2] > 0.08).any()  # none of b's old top: changed (it was picked)
    front = np.asarray(merged["front"].points)
    assert len(front) == len(a)  # front keeps a (unchanged), loses b (changed)
    assert np.asarray(merged["front"].origins).max() == 2.0  # its points keep their sensor origins


def test_a_partial_sweep_replaces_its_view_only_where_it_swept():
    a, b = _patch(0.45, 0.10, 0.06), _patch(0.60, -0.10, 0.09, half=0.06)
    old = np.vstack([a, b])
    views = {"up": Scan(points=old, origins=np.zeros((len(old), 3)))}
    new_b = _patch(0.60, -0.10, 0.0, n=1600, half=0.06, seed=4)  # only around b, which was picked
    new = Scan(points=new_b, origins=np.ones((len(new_b), 3)))
    merged = merge_views(views, {"up": new}, np.zeros((0, 2), int))
    up, origin = np.asarray(merged["up"].points), np.asarray(merged["up"].origins)[:, 0]
    assert ((origin == 0.0) & (up[:, 1] > 0.05)).sum() == len(a)  # a lies outside the sweep: its points stay
    inner = (np.abs(up[:, 0] - 0.60) < 0.035) & (np.abs(up[:, 1] + 0.10) < 0.035)
    assert (origin[inner] == 1.0).all()  # well inside the sweep: only what it saw now
    assert len(up) > len(new_b) + len(a)  # on the sweep's edge ring the old points stay too


def test_the_changed_cells_are_handed_on_as_one_box_a_connected_group():
    cells = np.array([[10, 10], [11, 10], [11, 11], [30, 5]])
    boxes = cell_boxes(cells, 0.0, 0.4)
    assert len(boxes) == 2
    (lo, hi), (lo2, _) = sorted(boxes)
    np.testing.assert_allclose(lo, (0.20, 0.20, 0.0))
    np.testing.assert_allclose(hi, (0.24, 0.24, 0.4))
    np.testing.assert_allclose(lo2, (0.60, 0.10, 0.0))
    assert cell_boxes(np.zeros((0, 2), int), 0.0, 0.4) == []


def test_the_lines_over_a_picked_part_are_a_run_of_the_view_and_the_region_its_box():
    from common.kinematics import lrf_poses
    from common.robot import Q_WAIT

    # a nod: the wrist's last joints turned step by step from the waiting posture (the LRF looks down)
    q = np.tile(np.asarray(Q_WAIT, dtype=float), (60, 1))
    q[:, 3] += np.linspace(-0.25, 0.25, 60)
    T = lrf_poses(q)
    model = CylinderModel(radius_m=0.03, length_m=0.15)
    lying = np.eye(4)
    lying[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # axis along x
    # where the middle line's plane meets the table: the part lies across it
    o, n, z = T[30, :3, 3], T[30, :3, 0], T[30, :3, 2]
    hit = o + z * (0.03 - o[2]) / z[2]
    lying[:3, 3] = hit
    lo, hi = region_box([(model, lying)], 0.01, 0.0)
    np.testing.assert_allclose(lo, (hit[0] - 0.085, hit[1] - 0.04, -0.01), atol=1e-9)  # table or below
    np.testing.assert_allclose(hi, (hit[0] + 0.085, hit[1] + 0.04, 0.07), atol=1e-9)
    first, last = lines_through(q, lo, hi)
    assert first < 30 < last and (first, last) != (0, 59)
    d = lambda i, p: float(T[i, :3, 0] @ (np.asarray(p) - T[i, :3, 3]))  # noqa: E731
    corners = [(x, y, zz) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for zz in (lo[2], hi[2])]
    for i in (first - 1, last + 1):  # the lines just outside the run (past the margin) miss the box
        if 0 <= i < 60 and i not in (first, last):
            assert len({np.sign(d(i, c)) for c in corners}) == 1
    assert abs(n @ (hit - o)) < 1e-9
    assert lines_through(q, (5.0, 5.0, 0.0), (5.1, 5.1, 0.1)) is None  # far off: no line passes over it


def test_a_lone_disagreeing_cell_is_grown_for_the_merge_but_counted_alone():
    old = _patch(0.45, 0.10, 0.06)
    new = np.vstack([old, _patch(0.61, -0.09, 0.05, n=5, half=0.004, seed=5)])  # 5 points 4 cm off anything
    ch = changed_cells(old, new, [], 0.06, 0.012)
    assert len(ch.hit) == 1 and len(ch.cells) == 9  # a 20 mm cell: not a part that moved (a top is ~20 cells)
