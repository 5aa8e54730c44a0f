"""A coarse "is anything near?" grid for the broad phase: which robot parts could touch any obstacle at all.

The boxes of every environment item (each occupied cell of the cloud, each fitted object and wall) are
rasterised into a grid of ``cell_m`` cubes [m]; each grid cell stores its Chebyshev distance k [cells] to
the nearest occupied one, up to ``reach_m``. A sphere of radius r centred in a cell at distance k is at least
(k - 1) * cell_m from every obstacle, so it can only touch one if (k - 1) * cell_m <= r: one array lookup a
sphere instead of a test against every box. Conservative by construction; spheres larger than the reach are
always "near", and so are spheres centred below the grid when it is cut off under the floor (``floor_z_m``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from common.collision.environment import EnvItem

__all__ = ["NearGrid"]


@lru_cache(maxsize=4)
def _offsets(small: int) -> np.ndarray:
    off = np.stack(np.meshgrid(*(np.arange(small),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    off.setflags(write=False)
    return off


def _occupancy(shape: tuple[int, ...], a: np.ndarray, z: np.ndarray, small: int = 4) -> np.ndarray:
    """Boolean grid of ``shape`` with the index boxes [a, z) (B, 3) set: boxes up to ``small`` cells a side
    in one scatter, larger ones (walls, long objects) a slice each."""
    occ = np.zeros(shape, dtype=bool)
    ext = z - a
    few = (ext <= small).all(axis=1)
    if few.any():
        off = _offsets(small)
        inside = (off[None] < ext[few][:, None]).all(axis=2)  # (B, small^3)
        idx = (a[few][:, None] + off[None])[inside]
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    for i in np.flatnonzero(~few):
        occ[a[i, 0]:z[i, 0], a[i, 1]:z[i, 1], a[i, 2]:z[i, 2]] = True
    return occ


def _chebyshev(occ: np.ndarray, k_max: int) -> np.ndarray:
    """Chebyshev distance [cells] (int16) of every cell of ``occ`` to the nearest occupied one, ``k_max + 1``
    beyond ``k_max``: one dilation by a cell along each axis a pass, the passes not yet reached counted."""
    dist = (~occ).astype(np.int16)
    cur, nxt = occ.copy(), np.empty_like(occ)
    views = []
    for ax in range(3):
        a, b = [slice(None)] * 3, [slice(None)] * 3
        a[ax], b[ax] = slice(1, None), slice(None, -1)
        views.append((tuple(a), tuple(b)))
    for _ in range(k_max):
        for a, b in views:
            np.copyto(nxt, cur)
            np.logical_or(nxt[a], cur[b], out=nxt[a])
            np.logical_or(nxt[b], cur[a], out=nxt[b])
            cur, nxt = nxt, cur
        dist += ~cur
    return dist


_STATIC: dict[tuple, NearGrid] = {}


class NearGrid:
    """Built once per request from every item of the world (a superset of any context's items).

    ``static`` items (exact primitives that repeat from request to request and lie apart from the rest:
    the drop-off walls) have their own grid, cached; both grids sit on one lattice of ``cell_m`` (origins
    at whole cells), so the request's distances are computed over its own items' box only and the two
    clearance tables are merged into one (the smaller clearance of each cell): one lookup, the same
    conservative answer."""

    def __init__(self, items: list[EnvItem], cell_m: float = 0.05, reach_m: float = 0.3,
                 floor_z_m: float | None = None, static: list[EnvItem] | tuple = (), aligned: bool = False):
        self.cell, self.reach = float(cell_m), float(reach_m)
        aligned = aligned or len(static) > 0
        los = [e.lo.reshape(1, 3) if e.cells_lo is None else e.cells_lo for e in items]
        his = [e.hi.reshape(1, 3) if e.cells_lo is None else e.cells_hi for e in items]
        self.empty = sum(len(b) for b in los) == 0
        k_max = math.ceil(self.reach / self.cell) + 1
        self._far = k_max * self.cell
        if not self.empty:
            b_lo, b_hi = np.vstack(los), np.vstack(his)
            lo, hi = b_lo.min(axis=0), b_hi.max(axis=0)
            pad = self.reach + 2 * self.cell
            self.origin = lo - pad
            if floor_z_m is not None:  # nothing to grid far below the floor: centres down there count as near
                self.origin[2] = max(self.origin[2], min(float(floor_z_m), lo[2]) - 2 * self.cell)
            if aligned:  # on the lattice of whole cells (a little more padding)
                self.cell_idx = np.floor(self.origin / self.cell).astype(int)
                self.origin = self.cell_idx * self.cell
            self.shape = np.ceil((hi + pad - self.origin) / self.cell).astype(int) + 1
            occ = _occupancy(tuple(self.shape), np.floor((b_lo - self.origin) / self.cell).astype(int),
                             np.floor((b_hi - self.origin) / self.cell).astype(int) + 1)
            self.dist = _chebyshev(occ, k_max)
            if not aligned:
                self.cell_idx = np.zeros(3, dtype=int)  # its own lattice
        st = _static_grid(list(static), self.cell, self.reach, floor_z_m) if len(static) else None
        grids = [g for g in (self, st) if g is not None and not g.empty]
        if not grids:
            return
        # (k - 1) * cell_m per cell, in a border of one cell: beyond the reach outside the grid, except
        # under a floor cut, where anything counts as near. With static items: one table over both grids'
        # boxes, each cell the smaller clearance, and under a floor cut every cell below either one's bottom
        i_lo = np.min([g.cell_idx for g in grids], axis=0)
        i_hi = np.max([g.cell_idx + g.shape for g in grids], axis=0)
        clear = np.full(tuple(i_hi - i_lo + 2), self._far)
        for g in grids:
            a = g.cell_idx - i_lo + 1
            sub = clear[a[0]:a[0] + g.shape[0], a[1]:a[1] + g.shape[1], a[2]:a[2] + g.shape[2]]
            np.minimum(sub, (g.dist - 1.0) * g.cell if g is self else g._clear[1:-1, 1:-1, 1:-1], out=sub)
        if floor_z_m is not None:
            clear[:, :, :max(g.cell_idx[2] for g in grids) - i_lo[2] + 1] = -1.0
        if aligned:
            self.origin = i_lo * self.cell
        self.cell_idx, self.shape, self.empty = i_lo, i_hi - i_lo, False
        self._clear, self._top = clear, self.shape + 1

    def near(self, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Mask (...) of spheres (centres (..., 3), radii broadcastable to (...) [m]) that may touch an
        item."""
        if self.empty:
            return np.zeros(np.broadcast_shapes(centres.shape[:-1], np.shape(radii)), dtype=bool)
        idx = np.floor((centres - self.origin) / self.cell).astype(int) + 1
        np.clip(idx, 0, self._top, out=idx)  # outside the grid: its border cells
        return (self._clear[idx[..., 0], idx[..., 1], idx[..., 2]] <= radii) | (radii > self.reach)


def _static_grid(items: list[EnvItem], cell_m: float, reach_m: float, floor_z_m: float | None) -> NearGrid:
    """The lattice-aligned grid of items that repeat from request to request, cached by their boxes."""
    key = (cell_m, reach_m, floor_z_m, *((e.lo.tobytes(), e.hi.tobytes()) for e in items))
    got = _STATIC.get(key)
    if got is None:
        got = NearGrid(items, cell_m, reach_m, floor_z_m, aligned=True)
        if len(_STATIC) >= 16:
            _STATIC.clear()
        _STATIC[key] = got
    return got
