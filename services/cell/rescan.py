"""After a pick, re-scan only what changed (pure): one of the views swept again, and the cloud the cell keeps
updated where the pile changed and kept where it did not.

The changed region is a set of cells of a grid over the table (``cell_m`` square) where the view swept again
sees a surface that no kept view had within ``tol_m`` (something moved there, or left and uncovered what lay
below), with at least ``min_points`` such points, grown by one cell. The cloud kept for recognition and the
planners: that view's new points, and every other view's points outside the region and off the picked part
(``part_points``). New parts are searched for in the region and around where the picked part lay. Lengths [m].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from common.kinematics import lrf_poses
from common.messages.recognition import Scan

__all__ = ["Changed", "cell_boxes", "cells_box", "changed_cells", "lines_through", "merge_views", "outside",
           "part_points", "region_box", "swept_cells"]


class Changed(NamedTuple):
    """The cells (integer (i, j) of the grid, (K, 2)) where the new sweep disagrees with the kept cloud (grown
    by a cell), those to search for new parts in (the former and around what was picked), how many new points
    disagreed, and the disagreeing cells themselves (not grown)."""

    cells: np.ndarray
    search: np.ndarray
    n_disagreeing: int
    hit: np.ndarray = np.zeros((0, 2), np.int64)


def _cells(xy: np.ndarray, cell_m: float) -> np.ndarray:
    return np.floor(np.asarray(xy, dtype=float) / cell_m).astype(np.int64)


def _vacated(old_up: np.ndarray, new: np.ndarray, tol_m: float, cell_m: float, min_points: int,
             min_gone: int = 10) -> np.ndarray:
    """The cells wholly inside a sweep from above (``new``, at least ``min_points`` of its points there) where
    at least ``min_gone`` kept points lie higher than anything it sees there now by more than ``tol_m``: what
    was there left (a sweep from above would see it)."""
    inner = swept_cells(new, cell_m)
    if not len(inner) or not len(old_up):
        return np.zeros((0, 2), np.int64)
    lo = inner.min(axis=0)
    span = inner.max(axis=0) - lo + 1
    c = _cells(new[:, :2], cell_m) - lo
    ok = np.all((c >= 0) & (c < span), axis=1)
    top, n_new = np.full(span, -np.inf), np.zeros(span, int)
    np.maximum.at(top, tuple(c[ok].T), new[ok, 2])
    np.add.at(n_new, tuple(c[ok].T), 1)
    z_new = np.where(n_new > 0, top, np.inf)  # no new point in a cell: nothing to compare with
    # the kept points over what the sweep sees now, per cell: a side view's range noise is horizontal and
    # smears a wall's or part's edge a few mm into the next cell, so one such point is no departure
    c = _cells(old_up[:, :2], cell_m) - lo
    ok = np.all((c >= 0) & (c < span), axis=1)
    above = old_up[ok, 2] > z_new[tuple(c[ok].T)] + tol_m
    n_above = np.zeros(span, int)
    np.add.at(n_above, tuple(c[ok][above].T), 1)
    ii = tuple((inner - lo).T)
    gone = (n_new[ii] >= min_points) & (n_above[ii] >= min_gone)
    return inner[gone]


def changed_cells(old: np.ndarray, new: np.ndarray, picked_xy: list[np.ndarray], radius_m: float, tol_m: float,
                  cell_m: float = 0.02, min_points: int = 3, z_min_m: float = 0.012,
                  from_above: bool = False) -> Changed:
    """Where the pile changed between the kept points ``old`` (N, 3) (every view's) and the new sweep's ``new``
    (M, 3): the cells where at least ``min_points`` new points lie farther than ``tol_m`` from any kept one
    (points at or below ``z_min_m``, the table, are left out), and, for a sweep ``from_above``, those it
    sees lower than the kept points by more than ``tol_m`` (a part left: ``_vacated``), grown by a cell; to
    search: those and the cells within ``radius_m`` of each of ``picked_xy`` (what lay under the picked
    part)."""
    new_up = new[new[:, 2] > z_min_m]
    old_up = old[old[:, 2] > z_min_m]
    if len(old_up) and len(new_up):
        d, _ = cKDTree(old_up).query(new_up, k=1, distance_upper_bound=tol_m)
        far = new_up[~np.isfinite(d)]
    else:
        far = new_up
    none = np.zeros((0, 2), np.int64)
    cells, counts = np.unique(_cells(far[:, :2], cell_m), axis=0, return_counts=True) if len(far) else (
        none, np.zeros(0, int))
    hit = cells[counts >= min_points]
    if from_above:
        hit = np.unique(np.vstack([hit, _vacated(old_up, new, tol_m, cell_m, min_points)]), axis=0)
    grown = (hit[:, None, :] + np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1)])[None]).reshape(-1, 2)
    grown = np.unique(grown, axis=0) if len(grown) else none
    r = int(np.ceil(radius_m / cell_m))
    disc = np.array([[i, j] for i in range(-r, r + 1) for j in range(-r, r + 1)
                     if (i * i + j * j) * cell_m**2 <= (radius_m + cell_m) ** 2])
    around = [_cells(np.asarray(p, dtype=float)[None, :2], cell_m) + disc for p in picked_xy]
    search = np.unique(np.vstack([grown, *around]), axis=0) if around else grown
    return Changed(grown, search, len(far), hit)


def part_points(points: np.ndarray, model, T_base_object: np.ndarray, margin_m: float) -> np.ndarray:
    """Mask (N,) of the points within ``margin_m`` [m] of a part (``model`` at ``T_base_object``): the
    picked part's own points, which the kept views lose."""
    T = np.asarray(T_base_object, dtype=float)
    local = (np.asarray(points, dtype=float) - T[:3, 3]) @ T[:3, :3]
    near = np.linalg.norm(local, axis=1) < model.bounding_radius_m + margin_m
    out = np.zeros(len(local), bool)
    if near.any():
        out[near] = model.signed_distance(local[near]) <= margin_m
    return out


def _in_cells(points: np.ndarray, cells: np.ndarray, cell_m: float) -> np.ndarray:
    """Mask (N,) of the points whose xy lies in one of ``cells``."""
    if not len(cells) or not len(points):
        return np.zeros(len(points), bool)
    c = _cells(points[:, :2], cell_m)
    lo = cells.min(axis=0)
    span = cells.max(axis=0) - lo + 1
    grid = np.zeros(span, bool)
    grid[tuple((cells - lo).T)] = True
    inside = np.all((c >= lo) & (c < lo + span), axis=1)
    out = np.zeros(len(points), bool)
    out[inside] = grid[tuple((c[inside] - lo).T)]
    return out


def swept_cells(points: np.ndarray, cell_m: float = 0.02) -> np.ndarray:
    """The grid cells (K, 2) wholly inside what a sweep's ``points`` (N, 3) cover: the cells they fall in,
    less the outermost ring (a cell on the strip's edge is only partly seen: its old points stay)."""
    if not len(points):
        return np.zeros((0, 2), np.int64)
    c = np.unique(_cells(np.asarray(points)[:, :2], cell_m), axis=0)
    lo = c.min(axis=0)
    grid = np.zeros(c.max(axis=0) - lo + 1, bool)
    grid[tuple((c - lo).T)] = True
    inner = ndimage.binary_erosion(grid, structure=np.ones((3, 3)))
    return np.argwhere(inner) + lo


def merge_views(views: dict[str, Scan], new: dict[str, Scan], cells: np.ndarray, cell_m: float = 0.02,
                drop=None) -> dict[str, Scan]:
    """The kept views with the views of ``new`` scanned again (wholly or the lines over a region): a view's
    new points replace its old ones where its new sweep covers (``swept_cells``; the same viewpoint: what it
    sees now) and its old ones elsewhere stay; every view's kept points are lost in the changed ``cells`` and
    where ``drop(points)`` marks (the picked part's own)."""
    covered = {k: swept_cells(np.asarray(v.points), cell_m) for k, v in new.items()}
    out = {}
    for k, v in views.items():
        pts = np.asarray(v.points)
        keep = ~_in_cells(pts, cells, cell_m)
        if k in new:
            keep &= ~_in_cells(pts, covered[k], cell_m)
        if drop is not None:
            keep &= ~drop(pts)
        if k in new:
            out[k] = Scan(points=np.vstack([pts[keep], np.asarray(new[k].points)]),
                          origins=np.vstack([np.asarray(v.origins)[keep], np.asarray(new[k].origins)]))
        elif keep.any():
            out[k] = Scan(points=pts[keep], origins=np.asarray(v.origins)[keep])
    for k, v in new.items():
        out.setdefault(k, v)
    return out


def outside(cells: np.ndarray, lo, hi, cell_m: float = 0.02) -> np.ndarray:
    """The grid ``cells`` (K, 2) whose centre lies outside the xy box ``lo``..``hi`` [m]: where the pile changed
    beyond the picked part's footprint (a neighbour moved)."""
    if not len(cells):
        return cells
    c = (np.asarray(cells, dtype=float) + 0.5) * cell_m
    inside = np.all((c >= np.asarray(lo)[:2]) & (c <= np.asarray(hi)[:2]), axis=1)
    return cells[~inside]


def cells_box(cells: np.ndarray, margin_m: float, z_min_m: float, z_max_m: float, cell_m: float = 0.02
              ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The box ((min xyz), (max xyz)) [m] over grid ``cells`` (K >= 1, 2), grown by ``margin_m`` in xy."""
    lo, hi = cells.min(axis=0) * cell_m - margin_m, (cells.max(axis=0) + 1) * cell_m + margin_m
    return (float(lo[0]), float(lo[1]), float(z_min_m)), (float(hi[0]), float(hi[1]), float(z_max_m))


def cell_boxes(cells: np.ndarray, z_min_m: float, z_max_m: float, cell_m: float = 0.02
               ) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """The changed region as boxes ((min xyz), (max xyz)) [m]: one a connected group of cells (8-connected),
    its cells' bounding box, from ``z_min_m`` to ``z_max_m`` (what recognition searches for new parts in)."""
    if not len(cells):
        return []
    lo = cells.min(axis=0)
    grid = np.zeros(cells.max(axis=0) - lo + 1, bool)
    grid[tuple((cells - lo).T)] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3)))
    out = []
    for sl in ndimage.find_objects(labels):
        i0, j0 = sl[0].start + lo[0], sl[1].start + lo[1]
        i1, j1 = sl[0].stop + lo[0], sl[1].stop + lo[1]
        out.append(((float(i0 * cell_m), float(j0 * cell_m), float(z_min_m)),
                    (float(i1 * cell_m), float(j1 * cell_m), float(z_max_m))))
    return out


def region_box(parts: list[tuple[object, np.ndarray]], margin_m: float, z_min_m: float
               ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The box ((min xyz), (max xyz)) [m] around the picked parts ((model, T_base_object) each: its oriented
    box, ``half_extents_m``, grown by ``margin_m``) from ``z_min_m`` (the table) up: what a re-scan sweeps
    again (what lay under a part is within its footprint; a neighbour it disturbed shows as a change there)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for model, T in parts:
        T = np.asarray(T, dtype=float)
        half = np.abs(T[:3, :3]) @ np.asarray(model.half_extents_m, dtype=float) + margin_m
        lo, hi = np.minimum(lo, T[:3, 3] - half), np.maximum(hi, T[:3, 3] + half)
    lo[2] = min(lo[2], z_min_m)
    return tuple(float(x) for x in lo), tuple(float(x) for x in hi)


def lines_through(q_lines: np.ndarray, lo, hi, margin_lines: int = 1) -> tuple[int, int] | None:
    """The first and last of a view's solved lines (joints (L, 6) [rad]) whose scan plane (the LRF's y-z
    plane) passes through the box ``lo``..``hi`` [m], grown by ``margin_lines`` each side; None if none does.
    A nod turns the plane monotonically, so the lines that cut the box are one run."""
    T = lrf_poses(np.asarray(q_lines, dtype=float))
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    # each corner's signed distance to each line's plane: its normal is the LRF x axis, through its origin
    d = np.einsum("lk,lck->lc", T[:, :3, 0], corners[None] - T[:, None, :3, 3])
    cuts = np.flatnonzero((d.min(axis=1) <= 0.0) & (d.max(axis=1) >= 0.0))
    if not len(cuts):
        return None
    return max(int(cuts[0]) - margin_lines, 0), min(int(cuts[-1]) + margin_lines, len(T) - 1)
