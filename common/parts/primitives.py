"""The paper's primitives: the cylinder and the square pillar (frame and interface in ``common.parts.model``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.parts.model import MujocoGeom, ObjectModel, positive
from common.parts.symmetry import Symmetry

__all__ = ["CylinderModel", "SquarePillarModel"]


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
        object.__setattr__(self, "radius_m", positive("radius_m", self.radius_m))
        object.__setattr__(self, "length_m", positive("length_m", self.length_m))

    @property
    def half_extents_m(self) -> tuple[float, float, float]:
        return (self.radius_m, self.radius_m, self.length_m / 2)

    def sample_surface(self, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Grid on the side and rings on the caps at about ``spacing_m`` [m]; ``seed`` sets the phase."""
        s = positive("spacing_m", spacing_m)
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
        object.__setattr__(self, "side_m", positive("side_m", self.side_m))
        object.__setattr__(self, "length_m", positive("length_m", self.length_m))

    @property
    def half_extents_m(self) -> tuple[float, float, float]:
        return (self.side_m / 2, self.side_m / 2, self.length_m / 2)

    def sample_surface(self, spacing_m: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """A grid on each face at about ``spacing_m`` [m] (edges shared by faces appear on both)."""
        return _box_face_grid(np.asarray(self.half_extents_m), positive("spacing_m", spacing_m))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return _box_sdf(np.asarray(points, dtype=float).reshape(-1, 3), np.asarray(self.half_extents_m))

    def mujoco_geom(self) -> MujocoGeom:
        return MujocoGeom("box", self.half_extents_m)
