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

import numpy as np

from services.path.environment import EnvItem

__all__ = ["NearGrid"]


def _occupancy(shape: tuple[int, ...], a: np.ndarray, z: np.ndarray, small: int = 4) -> np.ndarray:
    """Boolean grid of ``shape`` with the index boxes [a, z) (B, 3) set: boxes up to ``small`` cells a side
    in one scatter, larger ones (walls, long objects) a slice each."""
    occ = np.zeros(shape, dtype=bool)
    ext = z - a
    few = (ext <= small).all(axis=1)
    if few.any():
        off = np.stack(np.meshgrid(*(np.arange(small),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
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


class NearGrid:
    """Built once per request from every item of the world (a superset of any context's items)."""

    def __init__(self, items: list[EnvItem], cell_m: float = 0.05, reach_m: float = 0.3,
                 floor_z_m: float | None = None):
        self.cell, self.reach = float(cell_m), float(reach_m)
        los = [e.lo.reshape(1, 3) if e.cells_lo is None else e.cells_lo for e in items]
        his = [e.hi.reshape(1, 3) if e.cells_lo is None else e.cells_hi for e in items]
        self.empty = sum(len(b) for b in los) == 0
        if self.empty:
            return
        b_lo, b_hi = np.vstack(los), np.vstack(his)
        lo, hi = b_lo.min(axis=0), b_hi.max(axis=0)
        pad = self.reach + 2 * self.cell
        self.origin = lo - pad
        if floor_z_m is not None:  # nothing to grid far below the floor: centres down there count as near
            self.origin[2] = max(self.origin[2], min(float(floor_z_m), lo[2]) - 2 * self.cell)
        self.shape = np.ceil((hi + pad - self.origin) / self.cell).astype(int) + 1
        occ = _occupancy(tuple(self.shape), np.floor((b_lo - self.origin) / self.cell).astype(int),
                         np.floor((b_hi - self.origin) / self.cell).astype(int) + 1)
        k_max = math.ceil(self.reach / self.cell) + 1
        self.dist = _chebyshev(occ, k_max)
        # (k - 1) * cell_m per cell, in a border of one cell: beyond the reach outside the grid, except
        # under a floor cut, where anything counts as near
        clear = np.full(tuple(self.shape + 2), k_max * self.cell)
        clear[1:-1, 1:-1, 1:-1] = (self.dist - 1.0) * self.cell
        if floor_z_m is not None:
            clear[:, :, 0] = -1.0
        self._clear, self._top = clear, self.shape + 1

    def near(self, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Mask (...) of spheres (centres (..., 3), radii broadcastable to (...) [m]) that may touch an
        item."""
        if self.empty:
            return np.zeros(np.broadcast_shapes(centres.shape[:-1], np.shape(radii)), dtype=bool)
        idx = np.floor((centres - self.origin) / self.cell).astype(int) + 1
        np.clip(idx, 0, self._top, out=idx)  # outside the grid: its border cells
        return (self._clear[idx[..., 0], idx[..., 1], idx[..., 2]] <= radii) | (radii > self.reach)
