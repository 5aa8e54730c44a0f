"""The wrist laser range finder: a 2-D line scanner cast with ``mj_multiRay``, the robot masked out.

Sensor frame: the ``lrf`` frame of ``common.robot`` (scan plane y-z, ray (0, sin a, cos a)); a sweep nods
the plane about the LRF y axis, so successive lines step along LRF x. A scan is a sequence of line poses.

Range model (defaults in ``LRFSpec``, a URG-04LX class sensor whose accuracy +-10 mm is read as ~3 sigma):
measured range = true range + N(0, sigma_m); no return outside [range_min_m, range_max_m], at grazing
incidence (|cos| < grazing_cos_min), or at random with probability ``dropout``. Each point keeps its line's
sensor origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from common.messages.sim import LRFSpec
from common.robot import lrf_ray_directions
from common.se3 import rot_y
from sim.world import RAY_GROUPS

__all__ = ["LRFScan", "beam_directions", "nod_poses", "scan_lines"]


@dataclass(frozen=True)
class LRFScan:
    """Points [m, base frame] (N, 3), each point's sensor origin (N, 3), the line each came from (N,), the
    geom it hit (N,) (truth, for tests only), and the line poses T_base_sensor (L, 4, 4)."""

    points: np.ndarray
    origins: np.ndarray
    line: np.ndarray
    geom: np.ndarray
    T_base_sensor: np.ndarray

    @staticmethod
    def concat(scans: list[LRFScan]) -> LRFScan:
        if not scans:
            z = np.zeros((0, 3))
            return LRFScan(z, z, np.zeros(0, int), np.zeros(0, int), np.zeros((0, 4, 4)))
        offs = np.cumsum([0] + [len(s.T_base_sensor) for s in scans[:-1]])
        return LRFScan(np.vstack([s.points for s in scans]), np.vstack([s.origins for s in scans]),
                       np.concatenate([s.line + o for s, o in zip(scans, offs, strict=True)]),
                       np.concatenate([s.geom for s in scans]),
                       np.concatenate([s.T_base_sensor for s in scans]))


def beam_directions(lrf: LRFSpec) -> np.ndarray:
    """(n_rays, 3) unit ray directions in the LRF frame (``common.robot.lrf_ray_directions``)."""
    return lrf_ray_directions(lrf.n_rays, lrf.fov_rad)


def nod_poses(T_base_sensor: np.ndarray, sweep_rad: float, n_lines: int) -> np.ndarray:
    """(n_lines, 4, 4) line poses nodding the scan plane about the LRF y axis over +-sweep_rad/2 around T."""
    out = np.empty((n_lines, 4, 4))
    angles = np.linspace(-sweep_rad / 2, sweep_rad / 2, n_lines) if n_lines > 1 else np.zeros(1)
    for i, b in enumerate(angles):
        out[i] = T_base_sensor
        out[i, :3, :3] = T_base_sensor[:3, :3] @ rot_y(b)
    return out


def scan_lines(model: mujoco.MjModel, data: mujoco.MjData, T_base_sensor: np.ndarray, lrf: LRFSpec,
               rng: np.random.Generator, set_line=None) -> LRFScan:
    """Cast one fan per line pose (L, 4, 4) against the current geom poses (robot masked out).

    ``set_line(i) -> T_base_sensor`` (optional) moves the arm for line i and returns the actual sensor pose,
    overriding ``T_base_sensor[i]``; without it the poses are used as given and nothing moves.
    """
    local = beam_directions(lrf)
    n = len(local)
    L = len(T_base_sensor)
    poses = np.array(T_base_sensor, dtype=float, copy=True)
    dist = np.empty((L, n))
    gid = np.empty((L, n), dtype=np.int32)
    nrm = np.empty((L, n, 3))
    dirs = np.empty((L, n, 3))
    d1, g1, n1 = np.empty(n), np.empty(n, dtype=np.int32), np.empty(n * 3)
    for i in range(L):
        if set_line is not None:
            poses[i] = set_line(i)
        R, o = poses[i, :3, :3], poses[i, :3, 3]
        v = local @ R.T
        mujoco.mj_multiRay(model, data, o.copy(), v.reshape(-1), RAY_GROUPS, 1, -1, g1, d1, n1, n,
                           lrf.range_max_m)
        dist[i], gid[i], nrm[i], dirs[i] = d1, g1, n1.reshape(n, 3), v
    cosi = np.abs(np.einsum("lnk,lnk->ln", nrm, dirs))
    ok = (gid >= 0) & (dist >= lrf.range_min_m) & (dist <= lrf.range_max_m) & (cosi >= lrf.grazing_cos_min)
    noise = rng.normal(0.0, lrf.sigma_m, size=dist.shape) if lrf.sigma_m > 0 else np.zeros_like(dist)
    keep = rng.random(dist.shape) >= lrf.dropout
    r = dist + noise
    ok &= keep & (r > 0)
    li, bi = np.nonzero(ok)
    origins = poses[li, :3, 3]
    points = origins + dirs[li, bi] * r[li, bi, None]
    return LRFScan(points=points, origins=origins, line=li, geom=gid[li, bi], T_base_sensor=poses)
