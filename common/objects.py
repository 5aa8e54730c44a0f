"""Object models: the paper's cylinder and square pillar (a user mesh is in ``common.mesh_model``).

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from common.errors import GeometryError
from common.symmetry import Symmetry, canonical_pose

__all__ = [
    "CylinderModel",
    "DegenerateSizeError",
    "GraspAxis",
    "MeshLoadError",
    "MujocoGeom",
    "ObjectModel",
    "SquarePillarModel",
    "Symmetry",
    "canonical_pose",
    "model_from_spec",
]

SHAPES = ("cylinder", "square_pillar", "mesh")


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


def _positive(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise DegenerateSizeError(name, value) from None
    if not math.isfinite(v) or v <= 0:
        raise DegenerateSizeError(name, value)
    return v


def _spacing(spacing_m: float) -> float:
    return _positive("spacing_m", spacing_m)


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
        """The documented representative of the pose's symmetry class (see ``common.symmetry``)."""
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


def _disc(radius: float, spacing: float, phase: float) -> np.ndarray:
    """Concentric rings filling a disc of ``radius`` at about ``spacing`` [m]; (M, 2)."""
    pts = [np.zeros((1, 2))]
    n_rings = max(1, round(radius / spacing))
    for i in range(1, n_rings + 1):
        rho = radius * i / n_rings
        n = max(6, round(2 * math.pi * rho / spacing))
        a = phase + 2 * math.pi * np.arange(n) / n
        pts.append(np.column_stack([rho * np.cos(a), rho * np.sin(a)]))
    return np.vstack(pts)


@dataclass(frozen=True)
class CylinderModel(ObjectModel):
    """A solid cylinder of ``radius_m`` and ``length_m`` [m], axis on z."""

    radius_m: float
    length_m: float
    model_id: str = "cylinder"
    symmetry: Symmetry = field(default=Symmetry(True, 0, True), init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius_m", _positive("radius_m", self.radius_m))
        object.__setattr__(self, "length_m", _positive("length_m", self.length_m))

    @property
    def half_extents_m(self) -> tuple[float, float, float]:
        return (self.radius_m, self.radius_m, self.length_m / 2)

    def sample_surface(self, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Grid on the side and rings on the caps at about ``spacing_m`` [m]; ``seed`` sets the phase."""
        s = _spacing(spacing_m)
        r, h = self.radius_m, self.length_m / 2
        phase = np.random.default_rng(seed).uniform(0, 2 * math.pi)
        n_a = max(8, round(2 * math.pi * r / s))
        n_z = max(2, round(self.length_m / s) + 1)
        a = phase + 2 * math.pi * np.arange(n_a) / n_a
        z = np.linspace(-h, h, n_z)[1:-1]
        A, Z = np.meshgrid(a, z)
        side = np.column_stack([r * np.cos(A.ravel()), r * np.sin(A.ravel()), Z.ravel()])
        side_n = np.column_stack([np.cos(A.ravel()), np.sin(A.ravel()), np.zeros(A.size)])
        disc = _disc(r, s, phase)
        caps, caps_n = [], []
        for sign in (1.0, -1.0):
            caps.append(np.column_stack([disc, np.full(len(disc), sign * h)]))
            caps_n.append(np.tile([0.0, 0.0, sign], (len(disc), 1)))
        return np.vstack([side, *caps]), np.vstack([side_n, *caps_n])

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        d = np.column_stack([np.hypot(p[:, 0], p[:, 1]) - self.radius_m, np.abs(p[:, 2]) - self.length_m / 2])
        return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)

    def mujoco_geom(self) -> MujocoGeom:
        return MujocoGeom("cylinder", (self.radius_m, self.length_m / 2))


def _box_sdf(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


def _box_face_grid(half: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    pts, nrm = [], []
    for ax in range(3):
        u, v = [i for i in range(3) if i != ax]
        gu = np.linspace(-half[u], half[u], max(2, round(2 * half[u] / spacing) + 1))
        gv = np.linspace(-half[v], half[v], max(2, round(2 * half[v] / spacing) + 1))
        U, V = np.meshgrid(gu, gv)
        for sign in (1.0, -1.0):
            p = np.zeros((U.size, 3))
            p[:, u], p[:, v], p[:, ax] = U.ravel(), V.ravel(), sign * half[ax]
            n = np.zeros_like(p)
            n[:, ax] = sign
            pts.append(p)
            nrm.append(n)
    return np.vstack(pts), np.vstack(nrm)


@dataclass(frozen=True)
class SquarePillarModel(ObjectModel):
    """A square pillar (box) of cross-section ``side_m`` x ``side_m`` and ``length_m`` [m], axis on z."""

    side_m: float
    length_m: float
    model_id: str = "square_pillar"
    symmetry: Symmetry = field(default=Symmetry(False, 4, True), init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "side_m", _positive("side_m", self.side_m))
        object.__setattr__(self, "length_m", _positive("length_m", self.length_m))

    @property
    def half_extents_m(self) -> tuple[float, float, float]:
        return (self.side_m / 2, self.side_m / 2, self.length_m / 2)

    def sample_surface(self, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """A grid on each face at about ``spacing_m`` [m] (edges shared by faces appear on both)."""
        return _box_face_grid(np.asarray(self.half_extents_m), _spacing(spacing_m))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return _box_sdf(np.asarray(points, dtype=float).reshape(-1, 3), np.asarray(self.half_extents_m))

    def mujoco_geom(self) -> MujocoGeom:
        return MujocoGeom("box", self.half_extents_m)


def model_from_spec(
    spec: dict, model_id: str | None = None, base_dir: str | Path | None = None
) -> ObjectModel:
    """Build a model from a spec dict: ``{"shape": "cylinder", "radius_m", "length_m"}``,
    ``{"shape": "square_pillar", "side_m", "length_m"}`` (the shared bench format) or
    ``{"shape": "mesh", "file", "symmetry"?: {"continuous_z", "z_order", "flip"}}``; a relative mesh
    ``file`` is read from ``base_dir``."""
    if not isinstance(spec, dict):
        raise GeometryError(f"model spec must be a dict, got {spec!r}")
    shape = spec.get("shape")
    extra = {"model_id": model_id} if model_id else {}
    try:
        if shape == "cylinder":
            return CylinderModel(spec["radius_m"], spec["length_m"], **extra)
        if shape == "square_pillar":
            return SquarePillarModel(spec["side_m"], spec["length_m"], **extra)
        if shape == "mesh":
            path = Path(spec["file"])
            if not path.is_absolute() and base_dir is not None:
                path = Path(base_dir) / path
            sym = spec.get("symmetry")
            if sym is not None:
                extra["symmetry"] = Symmetry(bool(sym.get("continuous_z", False)),
                                             int(sym.get("z_order", 1)), bool(sym.get("flip", False)))
            from common.mesh_model import MeshModel

            return MeshModel(str(path), **extra)
    except KeyError as exc:
        raise GeometryError(f"model spec {spec!r} lacks the field {exc.args[0]!r}") from None
    raise GeometryError(f"unknown shape {shape!r} in {spec!r}; valid shapes: {', '.join(SHAPES)}")
