"""Scan viewpoints: where the wrist LRF looks from, solved into joint-space sweeps once per world.

A ``Viewpoint`` puts the LRF origin at ``eye_m`` with its central ray aimed at ``target_m`` (base frame [m]),
the scan plane (LRF y-z) across the view; the sweep nods the plane about the LRF y axis over ``sweep_rad``,
so successive lines step along LRF x. Each line pose is solved by damped least squares on the MuJoCo model
(the LRF site), warm-started from the previous line and first from the waiting posture, so a sweep is a smooth
joint-space path. The default four views follow the paper: front, up, left, right.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.robot import Q_LOWER, Q_UPPER
from sim.arm import Arm
from sim.lrf import nod_poses

__all__ = ["DEFAULT_VIEWPOINTS", "Sweep", "Viewpoint", "look_at", "solve_site_ik", "solve_sweep"]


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


def _rot_err(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector of R_target R^T [rad] (base frame)."""
    E = R_target @ R.T
    w = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / 2
    s, c = np.linalg.norm(w), (np.trace(E) - 1) / 2
    ang = math.atan2(s, c)
    return w * (ang / s) if s > 1e-12 else (np.zeros(3) if c > 0 else np.array([math.pi, 0.0, 0.0]))


def solve_site_ik(arm: Arm, data: mujoco.MjData, site: int, T_target: np.ndarray, q0: np.ndarray,
                  iters: int = 100, tol_m: float = 1e-5, damping: float = 1e-3) -> tuple[np.ndarray, float]:
    """Joint config [rad] putting a robot site (``arm.lrf_site``, ``arm.tcp_site``) at T_target, computed on a
    scratch ``data``; returns (q, error) with error = |position error| + 0.1 m/rad |rotation error|."""
    m = arm.model
    q = np.array(q0, dtype=float)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    err = np.inf
    for _ in range(iters):
        data.qpos[arm.qpos_adr] = q
        mujoco.mj_kinematics(m, data)
        mujoco.mj_comPos(m, data)
        R = data.site_xmat[site].reshape(3, 3)
        e_rot = _rot_err(T_target[:3, :3], R)
        e = np.concatenate([T_target[:3, 3] - data.site_xpos[site], 0.1 * e_rot])
        err = float(np.linalg.norm(e))
        if err < tol_m:
            break
        mujoco.mj_jacSite(m, data, jp, jr, site)
        J = np.vstack([jp[:, arm.dof_adr], 0.1 * jr[:, arm.dof_adr]])
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), e)
        q = np.clip(q + np.clip(dq, -0.3, 0.3), Q_LOWER, Q_UPPER)
    return q, err


def solve_sweep(arm: Arm, vp: Viewpoint, n_lines: int, q_seed: np.ndarray) -> Sweep:
    """Solve every line of a viewpoint's sweep (on a scratch MjData; the world is not touched)."""
    data = mujoco.MjData(arm.model)
    data.qpos[:] = arm.data.qpos
    data.qpos[arm.qpos_adr] = q_seed
    mujoco.mj_kinematics(arm.model, data)
    y_seed = data.site_xmat[arm.lrf_site].reshape(3, 3)[:, 1]
    centre = look_at(np.asarray(vp.eye_m), np.asarray(vp.target_m), y_seed)
    poses = nod_poses(centre, vp.sweep_rad, n_lines)
    mid = n_lines // 2
    qs = np.zeros((n_lines, 6))
    errs = np.zeros(n_lines)
    qs[mid], errs[mid] = solve_site_ik(arm, data, arm.lrf_site, poses[mid], q_seed, iters=300)
    for order in (range(mid + 1, n_lines), range(mid - 1, -1, -1)):
        for i in order:
            prev = qs[i - 1] if i > mid else qs[i + 1]
            qs[i], errs[i] = solve_site_ik(arm, data, arm.lrf_site, poses[i], prev)
    reached = np.empty_like(poses)
    for i in range(n_lines):
        data.qpos[arm.qpos_adr] = qs[i]
        mujoco.mj_kinematics(arm.model, data)
        reached[i] = np.eye(4)
        reached[i, :3, :3] = data.site_xmat[arm.lrf_site].reshape(3, 3)
        reached[i, :3, 3] = data.site_xpos[arm.lrf_site]
    return Sweep(name=vp.name, q_rad=qs, T_base_lrf=reached, max_error_m=float(errs.max()))
