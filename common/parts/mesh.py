"""A user object model from a triangle mesh file (STL/PLY/OBJ), loaded with open3d."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.parts.model import GraspAxis, MeshLoadError, MujocoGeom, ObjectModel, positive
from common.parts.symmetry import NO_SYMMETRY, Symmetry

__all__ = ["MESH_SUFFIXES", "MeshModel"]

MESH_SUFFIXES = (".stl", ".ply", ".obj")


@dataclass(frozen=True, eq=False)
class MeshModel(ObjectModel):
    """A triangle mesh read from ``path`` (STL/PLY/OBJ, via open3d), used in the file's own frame, which
    must follow the model-frame convention (centred, long axis on z). Symmetry is none unless given."""

    path: str
    model_id: str = "mesh"
    symmetry: Symmetry = NO_SYMMETRY
    vertices: np.ndarray = field(init=False, repr=False)
    triangles: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = Path(self.path)
        if p.suffix.lower() not in MESH_SUFFIXES:
            raise MeshLoadError(f"mesh file '{p}' must end in one of {', '.join(MESH_SUFFIXES)}")
        if not p.is_file():
            raise MeshLoadError(f"mesh file '{p}' does not exist")
        import open3d as o3d

        mesh = o3d.io.read_triangle_mesh(str(p))
        v, t = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.triangles, dtype=np.int64)
        if len(t) == 0 or not np.all(np.isfinite(v)):
            raise MeshLoadError(f"mesh file '{p}' has no readable triangles ({len(v)} vertices)")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)

    @property
    def half_extents_m(self) -> tuple[float, float, float]:
        return tuple(float(x) for x in np.abs(self.vertices).max(axis=0))  # type: ignore[return-value]

    @property
    def bounding_radius_m(self) -> float:
        return float(np.linalg.norm(self.vertices, axis=1).max())

    @property
    def grasp_axis(self) -> GraspAxis:
        z = self.vertices[:, 2]
        return GraspAxis((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (float(z.min()), float(z.max())))

    def sample_surface(self, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Area-weighted random samples, about one per ``spacing_m``^2, deterministic given ``seed``."""
        s = positive("spacing_m", spacing_m)
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        cr = np.cross(b - a, c - a)
        area = 0.5 * np.linalg.norm(cr, axis=1)
        keep = area > 0
        n = max(1, round(area.sum() / (s * s)))
        rng = np.random.default_rng(seed)
        idx = rng.choice(np.flatnonzero(keep), size=n, p=area[keep] / area[keep].sum())
        u, v = rng.random(n), rng.random(n)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        pts = a[idx] + u[:, None] * (b[idx] - a[idx]) + v[:, None] * (c[idx] - a[idx])
        return pts, cr[idx] / np.linalg.norm(cr[idx], axis=1, keepdims=True)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Via open3d ray casting; meaningful for watertight meshes only."""
        import open3d as o3d

        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                            o3d.core.Tensor(self.triangles.astype(np.uint32)))
        q = o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return scene.compute_signed_distance(q).numpy().astype(float)

    def mujoco_geom(self) -> MujocoGeom:
        return MujocoGeom("mesh", (), str(Path(self.path).resolve()))
