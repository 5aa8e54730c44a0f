"""Closed-form UR5e inverse kinematics: all 8 branches, batched over many TCP poses (numpy).

Targets are T_base_tcp (4x4, robot ``base`` frame, the paper's hand frame Sigma_E); the fixed ``T_BASE_DH0``
and ``T_FLANGE_TCP`` of ``common.robot`` are composed in. Branch b = 4 * s1 + 2 * s5 + s3, with s1 the
shoulder (q1 = atan2 + / - acos), s5 the wrist (q5 = + / - acos) and s3 the elbow (q3 = + / - acos).
Solutions are the raw closed form, angles in (-pi, pi]; ``common.phi_s`` moves them to the turn nearest
the waiting posture. At the wrist singularity (sin q5 ~ 0) q6 is free; it is set to ``q6_free``.
Method: Hawkins, "Analytic inverse kinematics for the Universal Robots UR-5/UR-10 arms" (2013).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.errors import InvalidPose
from common.kinematics import dh_joint_transform, tcp_poses
from common.robot import DH_A, DH_D, T_BASE_DH0, T_FLANGE_TCP
from common.se3 import inv

__all__ = ["IkSolutions", "ik_tcp", "validate_poses"]

_T_DH0_BASE = inv(T_BASE_DH0)
_T_TCP_FLANGE = inv(T_FLANGE_TCP)
_EPS = 1e-12


class IkSolutions(NamedTuple):
    """``q`` (N, 8, 6) [rad] per pose and branch; ``valid`` (N, 8): the branch exists and reproduces the
    pose to ``tol``; ``pose_error`` (N, 8): max abs entry of FK(q) - T (inf where the branch is absent)."""

    q: np.ndarray
    valid: np.ndarray
    pose_error: np.ndarray


def validate_poses(T: np.ndarray, name: str = "T_base_tcp") -> np.ndarray:
    """``T`` as float64 (N, 4, 4); raise ``InvalidPose`` naming the first non-finite or non-rigid pose."""
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise InvalidPose(f"{name} must be (N, 4, 4) transforms, got shape {T.shape}")
    T = T.reshape(-1, 4, 4)
    finite = np.isfinite(T).all(axis=(1, 2))
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise InvalidPose(f"{name}[{i}] is not finite: {T[i].tolist()}")
    R = T[:, :3, :3]
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    bad = (err > 1e-6) | (np.linalg.det(R) < 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidPose(f"{name}[{i}] rotation is not orthonormal (|R R^T - I| = {err[i]:.2e})")
    return T


def ik_tcp(T_base_tcp: np.ndarray, tol: float = 1e-6, q6_free: float = 0.0) -> IkSolutions:
    """All IK branches for TCP poses ``T_base_tcp`` (4, 4) or (N, 4, 4)."""
    T = validate_poses(T_base_tcp)
    n = len(T)
    T06 = _T_DH0_BASE @ T @ _T_TCP_FLANGE
    d4, d6 = DH_D[3], DH_D[5]
    a2, a3 = DH_A[1], DH_A[2]
    p06 = T06[:, :3, 3]
    X, Y = T06[:, :3, 0], T06[:, :3, 1]
    p05 = p06 - d6 * T06[:, :3, 2]
    r = np.hypot(p05[:, 0], p05[:, 1])
    c1 = d4 / np.maximum(r, _EPS)
    ok1 = np.abs(c1) <= 1.0
    phi = np.arccos(np.clip(c1, -1.0, 1.0))
    base = np.arctan2(p05[:, 1], p05[:, 0]) + np.pi / 2
    q1 = np.stack([base + phi, base - phi], axis=1)  # (n, 2)
    s1, c1_ = np.sin(q1), np.cos(q1)
    c5 = (p06[:, None, 0] * s1 - p06[:, None, 1] * c1_ - d4) / d6
    ok5 = np.abs(c5) <= 1.0 + 1e-12
    a5 = np.arccos(np.clip(c5, -1.0, 1.0))
    q5 = np.stack([a5, -a5], axis=2)  # (n, 2, 2)
    sq5 = np.sin(q5)
    num = (-Y[:, None, None, 0] * s1[..., None] + Y[:, None, None, 1] * c1_[..., None])
    den = (X[:, None, None, 0] * s1[..., None] - X[:, None, None, 1] * c1_[..., None])
    singular = np.abs(sq5) < 1e-10
    safe = np.where(singular, 1.0, sq5)
    q6 = np.where(singular, q6_free, np.arctan2(num / safe, den / safe))
    # T14 = inv(T01) T06 inv(T45 T56)
    T01 = dh_joint_transform(q1, 0)[:, :, None]  # (n, 2, 1, 4, 4)
    T45 = dh_joint_transform(q5, 4)
    T56 = dh_joint_transform(q6, 5)
    T14 = inv(T01) @ T06[:, None, None] @ inv(T45 @ T56)  # (n, 2, 2, 4, 4)
    p13 = T14[..., :3, 3] - d4 * T14[..., :3, 1]
    L2 = (p13**2).sum(-1)
    c3 = (L2 - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    ok3 = np.abs(c3) <= 1.0 + 1e-12
    a3_ = np.arccos(np.clip(c3, -1.0, 1.0))
    q3 = np.stack([a3_, -a3_], axis=3)  # (n, 2, 2, 2)
    Lr = np.sqrt(L2)[..., None]
    q2 = -np.arctan2(p13[..., 1], -p13[..., 0])[..., None] + np.arcsin(
        np.clip(a3 * np.sin(q3) / np.maximum(Lr, _EPS), -1.0, 1.0))
    # Joints 2-4 are parallel: T14's rotation is Rz(q2 + q3 + q4) Rx(pi/2).
    q4 = np.arctan2(T14[..., 1, 0], T14[..., 0, 0])[..., None] - q2 - q3
    shape = (n, 2, 2, 2)
    q = np.stack([np.broadcast_to(q1[:, :, None, None], shape), q2, q3,
                  q4, np.broadcast_to(q5[..., None], shape), np.broadcast_to(q6[..., None], shape)], axis=-1)
    q = (q + np.pi) % (2 * np.pi) - np.pi
    q = q.reshape(n, 8, 6)
    exists = np.broadcast_to(ok1[:, None, None, None] & ok5[..., None, None] & ok3[..., None], shape)
    exists = exists.reshape(n, 8)
    err = np.abs(tcp_poses(q) - T[:, None]).max(axis=(2, 3))
    err = np.where(exists, err, np.inf)
    return IkSolutions(q, exists & (err <= tol), err)
