"""The acceptance test of a fitted pose on the full cloud: the measured points it confirms against the rays it
contradicts.

Every measured point p was seen along the ray from its sensor origin o, so the segment (o, p) is empty. A
pose whose solid, shrunk by a margin, lies across such a segment short of p is contradicted: the sensor saw
through it. The search cloud's free-space test (``verify.evaluate``) uses the inlier distance as the margin
(6 mm) on 6 mm voxels, which lets a fit stuck in a local minimum pass: a bolt end for end, shaft over head,
11 mm off; an L-angle a quarter turn off, one flange on its neighbour's face. Such fits explain most points
within 6 mm as well as the right pose does, but the right pose leaves almost every ray in free space. Here
the raw rays are tested at a margin of ``margin_m`` (2 mm: a contradiction needs a range error of twice it
beyond the surface, ~9 % of the points at the sim's 3 mm noise, and the ratio below counts them in both
the right and the wrong fits alike), and what a pose confirms counts the raw points within ``near_m`` of its
surface. Lengths [m], base frame unless named.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.recognition.icp import ModelCloud
from services.recognition.nn import row_norms
from services.recognition.preprocess import Scene
from services.recognition.verify import ray_set, see_through_rays

__all__ = ["FreeSpace", "free_space", "full_rays"]


@dataclass(frozen=True)
class FreeSpace:
    """``confirmed``: raw measured points within ``near_m`` of the posed surface; ``violations``: raw rays
    through the solid shrunk by the margin; ``share``: violations / (violations + confirmed), 0 for a pose
    the sensor agrees with everywhere, towards 1 for one it saw through."""

    confirmed: int
    violations: int

    @property
    def share(self) -> float:
        return self.violations / max(1, self.violations + self.confirmed)

    def score(self, weight: float) -> float:
        """Confirmed points less ``weight`` per violation: which of two poses of one part the cloud prefers."""
        return self.confirmed - weight * self.violations


def full_rays(scene: Scene) -> tuple[np.ndarray, ...]:
    """The ``verify.ray_set`` of every kept raw point. (Not the removed table's: its points within the plane
    distance of a flange lying on it are the flange's, and contradicted right fits; sinking into the table
    is ``Scene.penetrates_environment``'s test.)"""
    return ray_set(scene.full_points, scene.full_origins)


def free_space(model, mf: ModelCloud, T: np.ndarray, rays: tuple[np.ndarray, ...], margin_m: float = 0.002,
               near_m: float = 0.003) -> FreeSpace:
    """The test of pose ``T`` of ``model`` (``mf``: its fine model cloud) against ``rays`` (``full_rays``)."""
    points = rays[0]
    near = np.flatnonzero(row_norms(points - T[:3, 3]) < model.bounding_radius_m + near_m)
    _, d = mf.index.nearest((points[near] - T[:3, 3]) @ T[:3, :3])
    confirmed = int(np.count_nonzero(d < near_m))
    violations = see_through_rays(model, T, rays[0], rays[1], margin_m, unit=tuple(rays[2:4]))
    return FreeSpace(confirmed, violations)
