"""Forward kinematics: pinocchio on the generated URDF (the reference), and a batched numpy DH chain.

All poses are 4x4 transforms in the robot ``base`` frame (see ``common.robot``), lengths [m], angles [rad].
``tcp_pose(q)`` = T_base_tcp (the paper's hand frame Sigma_E); ``flange_pose``, ``lrf_pose`` likewise.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from common.errors import GeometryError
from common.robot import DH_A, DH_ALPHA, DH_D, JOINT_NAMES, T_BASE_DH0, T_FLANGE_LRF, T_FLANGE_TCP

__all__ = [
    "InvalidJointsError",
    "dh_flange_poses",
    "dh_joint_transform",
    "flange_pose",
    "frame_pose",
    "lrf_pose",
    "lrf_poses",
    "pin_model",
    "tcp_pose",
    "tcp_poses",
    "validate_q",
]


class InvalidJointsError(GeometryError):
    """A joint vector that is not 6 finite numbers [rad]."""


def validate_q(q: np.ndarray, name: str = "q") -> np.ndarray:
    """``q`` as float64 (..., 6), or raise ``InvalidJointsError`` naming the bad value."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (6,):
        order = ", ".join(JOINT_NAMES)
        raise InvalidJointsError(f"{name} must have 6 joint values ({order}), got shape {q.shape}")
    # One configuration (what a collision check gets) through the plain-float sum: a finite sum has only
    # finite terms, and np.isfinite's array temporaries made the whole-robot check 22 % slower per config.
    if math.isfinite(sum(q.tolist())) if q.ndim == 1 else np.isfinite(q).all():
        return q
    if not np.isfinite(q).all():
        bad = np.argwhere(~np.isfinite(q))[0]
        idx = tuple(int(b) for b in bad)
        raise InvalidJointsError(f"{name} has a non-finite value {q[idx]} at index {idx}")
    return q


@lru_cache(maxsize=1)
def pin_model():
    """The pinocchio model built from the generated URDF (cached; frames "flange", "tcp", "lrf")."""
    import pinocchio as pin

    from common.robot_xml import robot_urdf

    return pin.buildModelFromXML(robot_urdf())


def frame_pose(q: np.ndarray, frame: str = "tcp") -> np.ndarray:
    """T_base_<frame> (4x4) through pinocchio, for one configuration ``q`` (6,) [rad]."""
    import pinocchio as pin

    q = validate_q(q)
    model = pin_model()
    if not model.existFrame(frame):
        raise GeometryError(f"unknown frame '{frame}'; known: {', '.join(f.name for f in model.frames)}")
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, model.getFrameId(frame)).homogeneous.copy()


def tcp_pose(q: np.ndarray) -> np.ndarray:
    """T_base_tcp (4x4) for ``q`` (6,) [rad], through pinocchio."""
    return frame_pose(q, "tcp")


def flange_pose(q: np.ndarray) -> np.ndarray:
    return frame_pose(q, "flange")


def lrf_pose(q: np.ndarray) -> np.ndarray:
    """T_base_lrf: the LRF frame (scan plane y-z, central ray +z)."""
    return frame_pose(q, "lrf")


def dh_joint_transform(theta: np.ndarray, i: int) -> np.ndarray:
    """Standard DH transform of row i: Rz(theta) Tz(d) Tx(a) Rx(alpha), batched over ``theta`` (...,)."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(DH_ALPHA[i]), np.sin(DH_ALPHA[i])
    T = np.zeros((*theta.shape, 4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, DH_A[i] * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, DH_A[i] * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, DH_D[i]
    T[..., 3, 3] = 1.0
    return T


def _dh_chain(q: np.ndarray) -> np.ndarray:
    """T_base_flange (..., 4, 4): T_BASE_DH0 times the six DH joint transforms, batched over ``q``."""
    q = validate_q(q)
    T = np.broadcast_to(T_BASE_DH0, (*q.shape[:-1], 4, 4))
    for i in range(6):
        T = T @ dh_joint_transform(q[..., i], i)
    return T


def dh_flange_poses(q: np.ndarray) -> np.ndarray:
    """T_base_flange (..., 4, 4) from the DH table, batched over ``q`` (..., 6) [rad]."""
    return _dh_chain(q)


def tcp_poses(q: np.ndarray) -> np.ndarray:
    """T_base_tcp (..., 4, 4) from the DH table, batched over ``q`` (..., 6) [rad]."""
    return _dh_chain(q) @ T_FLANGE_TCP


def lrf_poses(q: np.ndarray) -> np.ndarray:
    """T_base_lrf (..., 4, 4) from the DH table, batched."""
    return _dh_chain(q) @ T_FLANGE_LRF
