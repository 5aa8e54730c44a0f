"""Scan viewpoints: where the wrist LRF looks from, solved into joint-space sweeps once per world.

A ``Viewpoint`` puts the LRF origin at ``eye_m`` with its central ray aimed at ``target_m`` (base frame [m]),
the scan plane (LRF y-z) across the view; the sweep nods the plane about the LRF y axis over ``sweep_rad``,
so successive lines step along LRF x. Each line pose is solved by the closed-form IK of ``common.ik``, on
the branch nearest the waiting posture and then nearest the neighbouring line, so a sweep is a smooth
joint-space path. The default four views follow the paper: front, up, left, right.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.errors import GeometryError
from common.ik import ik_tcp
from common.kinematics import lrf_pose
from common.robot import Q_LOWER, Q_UPPER, T_FLANGE_LRF, T_FLANGE_TCP
from common.se3 import inv
from sim.arm import Arm
from sim.lrf import nod_poses

__all__ = ["DEFAULT_VIEWPOINTS", "Sweep", "Viewpoint", "look_at", "solve_sweep"]


class Viewpoint(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    eye_m: tuple[float, float, float]
    target_m: tuple[float, float, float] = (0.54, 0.0, 0.05)
    sweep_rad: float = Field(math.radians(30.0), ge=0.0, le=math.pi)


DEFAULT_VIEWPOINTS = (
    Viewpoint(name="front", eye_m=(0.25, 0.0, 0.45)),
    Viewpoint(name="up", eye_m=(0.50, 0.0, 0.55)),
    Viewpoint(name="left", eye_m=(0.45, 0.38, 0.42)),
    Viewpoint(name="right", eye_m=(0.45, -0.38, 0.42)),
)


class Sweep(BaseModel):
    """A solved sweep: joint configs per line (L, 6) [rad] and the LRF poses they reach (L, 4, 4)."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    name: str
    q_rad: np.ndarray
    T_base_lrf: np.ndarray
    max_error_m: float


def look_at(eye: np.ndarray, target: np.ndarray, y_hint: np.ndarray) -> np.ndarray:
    """T_base_lrf at ``eye`` with +z towards ``target`` and y as close to ``y_hint`` as possible."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    y = np.asarray(y_hint, float) - z * float(np.dot(y_hint, z))
    if np.linalg.norm(y) < 1e-6:
        y = np.cross(z, [1.0, 0.0, 0.0])
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    T[:3, 3] = eye
    return T


def _nearest(q_branches: np.ndarray, valid: np.ndarray, q_near: np.ndarray) -> np.ndarray | None:
    """The valid branch nearest q_near, each joint at the 2 pi turn nearest q_near (within limits)."""
    if not valid.any():
        return None
    q = q_branches[valid]
    q = np.clip(q_near + (q - q_near + np.pi) % (2 * np.pi) - np.pi, Q_LOWER, Q_UPPER)
    return q[int(np.argmin(np.abs(q - q_near).sum(axis=1)))]


def solve_sweep(arm: Arm, vp: Viewpoint, n_lines: int, q_seed: np.ndarray) -> Sweep:
    """Solve every line of a viewpoint's sweep with the closed-form IK (``common.ik``): the middle line on
    the branch nearest q_seed, then outwards, each line nearest its neighbour (a smooth joint path). The
    reached LRF poses come from the MuJoCo model (a scratch MjData; the world is not touched)."""
    T_lrf_tcp = inv(T_FLANGE_LRF) @ T_FLANGE_TCP
    y_seed = lrf_pose(q_seed)[:3, 1]
    centre = look_at(np.asarray(vp.eye_m), np.asarray(vp.target_m), y_seed)
    poses = nod_poses(centre, vp.sweep_rad, n_lines)
    sol = ik_tcp(poses @ T_lrf_tcp)
    mid = n_lines // 2
    qs = np.zeros((n_lines, 6))
    order = [(mid, None), *((i, i - 1) for i in range(mid + 1, n_lines)),
             *((i, i + 1) for i in range(mid - 1, -1, -1))]
    for i, prev in order:
        q = _nearest(sol.q[i], sol.valid[i], q_seed if prev is None else qs[prev])
        if q is None:
            raise GeometryError(f"viewpoint '{vp.name}': line {i} of its sweep is out of reach "
                                f"(LRF at {np.round(poses[i, :3, 3], 3).tolist()})")
        qs[i] = q
    data = mujoco.MjData(arm.model)
    data.qpos[:] = arm.data.qpos
    reached = np.empty_like(poses)
    for i in range(n_lines):
        data.qpos[arm.qpos_adr] = qs[i]
        mujoco.mj_kinematics(arm.model, data)
        reached[i] = np.eye(4)
        reached[i, :3, :3] = data.site_xmat[arm.lrf_site].reshape(3, 3)
        reached[i, :3, 3] = data.site_xpos[arm.lrf_site]
    err = float(np.abs(reached[:, :3, 3] - poses[:, :3, 3]).max())
    return Sweep(name=vp.name, q_rad=qs, T_base_lrf=reached, max_error_m=err)
