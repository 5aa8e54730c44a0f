"""The part model's interface: what every part (a primitive or a user mesh) offers, and its value types.

Model frame (every model): centred on the object, long axis along +z. For the pillar, the faces are normal
to x and y. Lengths are in metres, angles in radians.

Each model offers
- ``sample_surface(spacing_m, seed)`` -> (points (N, 3), outward unit normals (N, 3)) in the model frame;
- ``symmetry`` (``Symmetry``) and ``canonical_pose(T_base_object)`` (one documented representative);
- ``grasp_axis`` (``GraspAxis``): the paper's "axis for grasping" (Fig. 6);
- ``half_extents_m``, ``bounding_radius_m``;
- ``mujoco_geom()`` (``MujocoGeom``): what it becomes in the MJCF;
- ``signed_distance(points)`` [m] (negative inside; analytic for the cylinder and pillar);
- ``convex_pieces`` (``ConvexPiece`` tuple): the true shape as convex pieces, for a concave part (a user mesh,
  from its convex decomposition); empty for the primitives, which every checker handles exactly;
- ``grasps`` (``PartGrasp`` tuple): a part's own grasp set in the model frame (a user mesh: antipodal grasps
  sampled when it was added); empty for the primitives, whose grasps come from the paper's five patterns
  along ``grasp_axis``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from common.errors import GeometryError
from common.parts.symmetry import Symmetry, canonical_pose

__all__ = ["ConvexPiece", "DegenerateSizeError", "GraspAxis", "MeshLoadError", "MujocoGeom", "ObjectModel", "PartGrasp",
           "positive"]


class DegenerateSizeError(GeometryError):
    """A model size that is not a finite positive number."""

    def __init__(self, name: str, value: object):
        self.name, self.value = name, value
        super().__init__(f"{name} must be a finite number > 0 [m], got {value!r}")


class MeshLoadError(GeometryError):
    """A mesh file that cannot be read, or that holds no triangles."""


class GraspAxis(NamedTuple):
    """The paper's axis for grasping (Fig. 6), in the model frame: the line ``origin_m + s * direction``,
    where a hand centre may sit for ``s`` in [``span_m[0]``, ``span_m[1]``] [m]. Planners subtract the
    finger half-width from the span themselves."""

    origin_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    span_m: tuple[float, float]


class MujocoGeom(NamedTuple):
    """An MJCF geom: ``type`` ("cylinder", "box", "mesh"), ``size`` as MJCF reads it (cylinder
    [radius, half-length], box [half x, half y, half z]; empty for mesh), and ``mesh_file`` for meshes."""

    type: str
    size: tuple[float, ...]
    mesh_file: str | None = None


class ConvexPiece(NamedTuple):
    """One convex piece of a part, model frame [m]: ``vertices`` (V, 3) of its hull, ``faces`` (F, 3) vertex
    indices (outward by the right-hand rule), and ``planes`` (F, 4): each face's outward unit normal n and
    offset d, so that the piece is {x : n . x <= d for every face}."""

    vertices: np.ndarray
    faces: np.ndarray
    planes: np.ndarray

    @classmethod
    def from_hull(cls, vertices: np.ndarray, faces: np.ndarray) -> ConvexPiece:
        """From a closed convex triangle mesh; the planes from its faces (degenerate faces dropped)."""
        v = np.asarray(vertices, dtype=float).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        n = np.cross(b - a, c - a)
        length = np.linalg.norm(n, axis=1)
        keep = length > 1e-12
        n = n[keep] / length[keep, None]
        return cls(v, f, np.column_stack([n, np.einsum("ij,ij->i", n, a[keep])]))

    def signed_distance_bound(self, points: np.ndarray) -> np.ndarray:
        """max over faces of (n . p - d) for points (N, 3), model frame [m]: negative inside, and a lower bound
        on the distance outside (exact across a face, short of it near an edge or a corner)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return (p @ self.planes[:, :3].T - self.planes[:, 3]).max(axis=1)


class PartGrasp(NamedTuple):
    """One grasp of a part's own grasp set: the TCP in the model frame, ``T_object_tcp`` (4, 4) (Z_E the
    approach, the fingers closing along Y_E, the TCP halfway between the contacts), the part's width between
    the fingers ``width_m`` [m], and a ``quality`` in [0, 1] (higher first)."""

    T_object_tcp: np.ndarray
    width_m: float
    quality: float


def positive(name: str, value: object) -> float:
    """``value`` as a float, or ``DegenerateSizeError`` naming ``name`` if it is not finite and > 0."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise DegenerateSizeError(name, value) from None
    if not math.isfinite(v) or v <= 0:
        raise DegenerateSizeError(name, value)
    return v


class ObjectModel:
    """Interface shared by the models; see the module docstring for the frame."""

    model_id: str
    symmetry: Symmetry

    @property
    def half_extents_m(self) -> tuple[float, float, float]:
        raise NotImplementedError

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the smallest origin-centred sphere holding the model [m]."""
        return float(np.linalg.norm(self.half_extents_m))

    @property
    def grasp_axis(self) -> GraspAxis:
        h = self.half_extents_m[2]
        return GraspAxis((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-h, h))

    def canonical_pose(self, T_base_object: np.ndarray) -> np.ndarray:
        """The documented representative of the pose's symmetry class (see ``common.parts.symmetry``)."""
        return canonical_pose(T_base_object, self.symmetry)

    def sample_surface(self, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def contains(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Boolean mask of points (model frame) inside the model grown by ``margin_m`` [m]."""
        return self.signed_distance(points) <= margin_m

    def mujoco_geom(self) -> MujocoGeom:
        raise NotImplementedError

    @property
    def convex_pieces(self) -> tuple[ConvexPiece, ...]:
        return ()

    @property
    def grasps(self) -> tuple[PartGrasp, ...]:
        return ()
