"""A user part from a triangle mesh file (STL/PLY/OBJ, loaded with open3d), with its convex decomposition and
its own grasp set when the part directory has them (``common.parts.store``, ``binpick part add``)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from common.parts.model import ConvexPiece, GraspAxis, MeshLoadError, MujocoGeom, ObjectModel, PartGrasp, positive
from common.parts.symmetry import NO_SYMMETRY, Symmetry

__all__ = ["MESH_SUFFIXES", "MeshModel"]

MESH_SUFFIXES = (".stl", ".ply", ".obj")


@dataclass(frozen=True, eq=False)
class MeshModel(ObjectModel):
    """A triangle mesh read from ``path`` (STL/PLY/OBJ, via open3d), used in the file's own frame, which
    must follow the model-frame convention (centred, long axis on z; ``binpick part add`` writes it so).
    Symmetry is none unless given. ``convex_files``: its convex pieces (same frame; none: the mesh's convex
    hull, one piece); ``grasps_file``: its grasp set (JSON, ``common.parts.store``); ``axis``: a declared
    grasp axis (None: the z axis over the mesh's z extent)."""

    path: str
    model_id: str = "mesh"
    symmetry: Symmetry = NO_SYMMETRY
    convex_files: tuple[str, ...] = ()
    grasps_file: str | None = None
    axis: GraspAxis | None = None
    vertices: np.ndarray = field(init=False, repr=False)
    triangles: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = Path(self.path)
        if not p.is_absolute():
            raise MeshLoadError(f"mesh file '{p}' must be an absolute path (resolve it against its catalogue)")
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
        if self.axis is not None:
            return self.axis
        z = self.vertices[:, 2]
        return GraspAxis((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (float(z.min()), float(z.max())))

    @cached_property
    def convex_pieces(self) -> tuple[ConvexPiece, ...]:
        """The convex decomposition's pieces (read once), or the convex hull of the mesh when it has none."""
        import open3d as o3d

        if not self.convex_files:
            hull, _ = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(self.vertices),
                                                o3d.utility.Vector3iVector(self.triangles)).compute_convex_hull()
            return (ConvexPiece.from_hull(np.asarray(hull.vertices), np.asarray(hull.triangles)),)
        pieces = []
        for f in self.convex_files:
            m = o3d.io.read_triangle_mesh(str(f))
            if len(m.triangles) == 0:
                raise MeshLoadError(f"convex piece '{f}' of part '{self.model_id}' has no readable triangles")
            pieces.append(ConvexPiece.from_hull(np.asarray(m.vertices), np.asarray(m.triangles)))
        return tuple(pieces)

    @cached_property
    def grasps(self) -> tuple[PartGrasp, ...]:
        """The part's grasp set (``common.parts.store.read_grasps``), best first; empty when it has none."""
        if self.grasps_file is None:
            return ()
        try:
            rows = json.loads(Path(self.grasps_file).read_text())["grasps"]
            return tuple(PartGrasp(np.asarray(g["T_object_tcp"], dtype=float).reshape(4, 4), float(g["width_m"]),
                                   float(g["quality"])) for g in rows)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise MeshLoadError(f"grasp set '{self.grasps_file}' of part '{self.model_id}' cannot be read: "
                                f"{exc}") from None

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

    @cached_property
    def _raycasting(self):
        import open3d as o3d

        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                            o3d.core.Tensor(self.triangles.astype(np.uint32)))
        return scene

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Via open3d ray casting (the scene built once); meaningful for watertight meshes only."""
        import open3d as o3d

        q = o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return self._raycasting.compute_signed_distance(q).numpy().astype(float)

    def mujoco_geom(self) -> MujocoGeom:
        return MujocoGeom("mesh", (), str(Path(self.path).resolve()))
