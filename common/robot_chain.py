"""The arm's kinematic chain as fixed transforms, shared by the MJCF and URDF generators and the DH FK.

Link i (``LINK_NAMES[i-1]``) has its origin at DH frame i-1 and its z on the axis of joint i; it turns with
q_i about its own z. ``T_PARENT_LINK[i]`` places link i in its parent at q_i = 0: ``T_BASE_DH0`` for the
shoulder, then the fixed part of DH row i-1, Tz(d) Tx(a) Rx(alpha). ``T_WRIST3_FLANGE`` closes the chain.
"""

from __future__ import annotations

import math

import numpy as np

from common.robot import DH_A, DH_ALPHA, DH_D, T_BASE_DH0

__all__ = ["T_PARENT_LINK", "T_WRIST3_FLANGE", "dh_fixed", "matrix_to_rpy", "rot_z_T"]


def dh_fixed(i: int) -> np.ndarray:
    """Tz(d_i) Tx(a_i) Rx(alpha_i) of DH row i (0-based)."""
    ca, sa = math.cos(DH_ALPHA[i]), math.sin(DH_ALPHA[i])
    if abs(ca) < 1e-15:
        ca = 0.0
    return np.array([[1.0, 0.0, 0.0, DH_A[i]], [0.0, ca, -sa, 0.0], [0.0, sa, ca, DH_D[i]], [0, 0, 0, 1.0]])


def rot_z_T(q: float) -> np.ndarray:
    c, s = math.cos(q), math.sin(q)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw [rad] with R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


T_PARENT_LINK = (T_BASE_DH0, *(dh_fixed(i) for i in range(5)))
T_WRIST3_FLANGE = dh_fixed(5)
