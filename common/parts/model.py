"""The part model's interface: what every part (a primitive or a user mesh) offers, and its value types.

Model frame (every model): centred on the object, long axis along +z. For the pillar, the faces are normal
to x and y. Lengths are in metres, angles in radians.

Each model offers
- ``sample_surface(spacing_m, seed)`` -> (points (N, 3), outward unit normals (N, 3)) in the model frame;
- ``symmetry`` (``Symmetry``) and ``canonical_pose(T_base_object)`` (one documented representative);
- ``grasp_axis`` (``GraspAxis``): the paper's "axis for grasping" (Fig. 6);
- ``half_extents_m``, ``bounding_radius_m``;
- ``mujoco_geom()`` (``MujocoGeom``): what it becomes in the MJCF;
- ``signed_distance(points)`` [m] (negative inside; analytic for the cylinder and pillar).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from common.errors import GeometryError
from common.parts.symmetry import Symmetry, canonical_pose

__all__ = ["DegenerateSizeError", "GraspAxis", "MeshLoadError", "MujocoGeom", "ObjectModel", "positive"]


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
