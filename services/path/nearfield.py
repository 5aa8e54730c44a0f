"""A coarse "is anything near?" grid for the broad phase: which robot parts could touch any obstacle at all.

The boxes of every environment item (each occupied cell of the cloud, each fitted object and wall) are
rasterised into a grid of ``cell_m`` cubes [m]; each grid cell stores its Chebyshev distance k [cells] to
the nearest occupied one, up to ``reach_m``. A sphere of radius r centred in a cell at distance k is at least
(k - 1) * cell_m from every obstacle, so it can only touch one if (k - 1) * cell_m <= r: one array lookup a
sphere instead of a test against every box. Conservative by construction; spheres larger than the reach are
always "near".
"""

from __future__ import annotations

import math

import numpy as np

from services.path.environment import EnvItem

__all__ = ["NearGrid"]


class NearGrid:
    """Built once per request from every item of the world (a superset of any context's items)."""

    def __init__(self, items: list[EnvItem], cell_m: float = 0.05, reach_m: float = 0.3):
        self.cell, self.reach = float(cell_m), float(reach_m)
        boxes = [(e.lo, e.hi) for e in items if e.cells_lo is None]
        for e in items:
            if e.cells_lo is not None:
                boxes += list(zip(e.cells_lo, e.cells_hi, strict=True))
        self.empty = not boxes
        if self.empty:
            return
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        pad = self.reach + 2 * self.cell
        self.origin = lo - pad
        self.shape = np.ceil((hi - lo + 2 * pad) / self.cell).astype(int) + 1
        occ = np.zeros(tuple(self.shape), dtype=bool)
        for b_lo, b_hi in boxes:
            a = np.floor((b_lo - self.origin) / self.cell).astype(int)
            z = np.floor((b_hi - self.origin) / self.cell).astype(int) + 1
            occ[a[0]:z[0], a[1]:z[1], a[2]:z[2]] = True
        k_max = math.ceil(self.reach / self.cell) + 1
        dist = np.full(occ.shape, k_max + 1, dtype=np.int16)
        dist[occ] = 0
        cur = occ
        for k in range(1, k_max + 1):  # one Chebyshev step a pass: dilate by one cell along each axis
            for ax in range(3):
                nxt = cur.copy()
                lo_s = [slice(None)] * 3
                hi_s = [slice(None)] * 3
                lo_s[ax], hi_s[ax] = slice(1, None), slice(None, -1)
                nxt[tuple(lo_s)] |= cur[tuple(hi_s)]
                nxt[tuple(hi_s)] |= cur[tuple(lo_s)]
                cur = nxt
            dist[cur & (dist > k)] = k
        self.dist = dist

    def near(self, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Mask (M,) of spheres (centres (M, 3), radii (M,) [m]) that may touch an item."""
        if self.empty:
            return np.zeros(len(centres), dtype=bool)
        idx = np.floor((centres - self.origin) / self.cell).astype(int)
        inside = ((idx >= 0) & (idx < self.shape)).all(axis=1)
        out = radii > self.reach
        i = idx[inside]
        k = self.dist[i[:, 0], i[:, 1], i[:, 2]]
        out[inside] |= (k.astype(float) - 1.0) * self.cell <= radii[inside]
        return out
