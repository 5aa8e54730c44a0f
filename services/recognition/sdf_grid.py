"""A part's signed distance sampled on a grid: "is this point deeper than d inside the solid?" for a part of
any shape by a lookup. The verification asks it for every measured point near every pose (points the solid
would hide count against it), and the axial search for every shift; through the part's convex pieces each
ask costs a pass over every piece (the T-pipe's 32 pieces: a third of a pile's recognition time), through
the mesh's ray casting more. The grid is built once per model, from the mesh's exact signed distance, and
interpolated trilinearly (errors well under the 4-8 mm depths asked, except within a voxel of a sharp
edge). Lengths [m], model frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SDFGrid", "sdf_grid"]


@dataclass(frozen=True)
class SDFGrid:
    """Signed distances (nx, ny, nz) [m] (negative inside) at ``origin + voxel * (i, j, k)``."""

    origin: np.ndarray
    voxel_m: float
    values: np.ndarray

    @classmethod
    def build(cls, model, voxel_m: float = 0.002, margin_m: float = 0.004) -> SDFGrid:
        """Over the model's box grown by ``margin_m``; beyond it every point is outside (distance >= margin)."""
        half = np.asarray(model.half_extents_m, dtype=float) + margin_m
        n = np.ceil(2 * half / voxel_m).astype(int) + 1
        origin = -half
        axes = [origin[i] + voxel_m * np.arange(n[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return cls(origin, float(voxel_m), model.signed_distance(grid).reshape(tuple(n)))

    def distance(self, p: np.ndarray) -> np.ndarray:
        """(P,) the interpolated signed distance at points ``p`` (P, 3); +inf outside the grid."""
        u = (np.asarray(p, dtype=float).reshape(-1, 3) - self.origin) / self.voxel_m
        n = np.array(self.values.shape)
        inside = np.all((u >= 0) & (u <= n - 1), axis=1)
        out = np.full(len(u), np.inf)
        if not inside.any():
            return out
        u = u[inside]
        i = np.minimum(np.floor(u).astype(np.int64), n - 2)
        f = u - i
        v, (x, y, z) = self.values, i.T
        fx, fy, fz = f.T
        c00 = v[x, y, z] * (1 - fx) + v[x + 1, y, z] * fx
        c01 = v[x, y, z + 1] * (1 - fx) + v[x + 1, y, z + 1] * fx
        c10 = v[x, y + 1, z] * (1 - fx) + v[x + 1, y + 1, z] * fx
        c11 = v[x, y + 1, z + 1] * (1 - fx) + v[x + 1, y + 1, z + 1] * fx
        out[inside] = (c00 * (1 - fy) + c10 * fy) * (1 - fz) + (c01 * (1 - fy) + c11 * fy) * fz
        return out

    def inside(self, p: np.ndarray, depth_m: float) -> np.ndarray:
        """(P,) bool: deeper than ``depth_m`` inside."""
        return self.distance(p) < -depth_m


_GRIDS: dict[int, tuple[object, SDFGrid]] = {}


def sdf_grid(model) -> SDFGrid:
    """The model's grid, built at its first use and kept (models are loaded once per process and cached)."""
    hit = _GRIDS.get(id(model))
    if hit is None or hit[0] is not model:
        if len(_GRIDS) > 64:
            _GRIDS.clear()
        hit = (model, SDFGrid.build(model))
        _GRIDS[id(model)] = hit
    return hit[1]
