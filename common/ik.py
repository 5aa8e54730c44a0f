"""Closed-form UR5e inverse kinematics: all 8 branches, batched over many TCP poses (numpy).

Targets are T_base_tcp (4x4, robot ``base`` frame, the paper's hand frame Sigma_E); the fixed ``T_BASE_DH0``
and ``T_FLANGE_TCP`` of ``common.robot`` are composed in. Branch b = 4 * s1 + 2 * s5 + s3, with s1 the
shoulder (q1 = atan2 + / - acos), s5 the wrist (q5 = + / - acos) and s3 the elbow (q3 = + / - acos).
Solutions are the raw closed form, angles in [-pi, pi); ``common.phi_s`` moves them to the turn nearest
the waiting posture. At the wrist singularity (sin q5 ~ 0) q6 is free; it is set to ``q6_free``.
Each pose's solutions are checked by the forward kinematics of the returned angles.

Written for speed, not as the textbook form: work arrays are branch-major ((s1, s5, s3, pose), a transform's
entries leading, so numpy runs over contiguous poses), T14 is in closed form and the verifying FK is fused
into the error. The plain form (batched 4x4 inverses and products, FK through ``common.kinematics``) took
11.1 us a pose against 6.0 here (1000 random poses, one core): IK is the geometry bench's IK stage and the
grasp search's largest cost after the hand checks (about 800 candidates a target).
Method: Hawkins, "Analytic inverse kinematics for the Universal Robots UR-5/UR-10 arms" (2013).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.errors import GeometryError, InvalidPose
from common.robot import DH_A, DH_ALPHA, DH_D, T_BASE_DH0, T_FLANGE_TCP
from common.se3 import inv

__all__ = ["IkSolutions", "ik_tcp", "validate_poses"]

_T_DH0_BASE = inv(T_BASE_DH0)
_T_TCP_FLANGE = inv(T_FLANGE_TCP)
_RB, _PB = T_BASE_DH0[:3, :3], T_BASE_DH0[:3, 3]
_RF, _PF = T_FLANGE_TCP[:3, :3], T_FLANGE_TCP[:3, 3]
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])[:, None]
_TWO_PI = 2 * np.pi
_D1, _D4, _D5, _D6 = DH_D[0], DH_D[3], DH_D[4], DH_D[5]
_A2, _A3 = DH_A[1], DH_A[2]
_EPS = 1e-12
# The closed form below is written out for the UR geometry: alpha = (pi/2, 0, 0, pi/2, -pi/2, 0), the
# offsets a only on joints 2 and 3, d2 = d3 = 0.
if not (np.allclose(DH_ALPHA, [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0], rtol=0, atol=1e-15)
        and not DH_A[[0, 3, 4, 5]].any() and not DH_D[[1, 2]].any()):
    raise GeometryError("common.ik's closed form needs the UR DH structure (alpha = pi/2, 0, 0, pi/2, -pi/2, 0; "
                        f"a1 = a4 = a5 = a6 = 0; d2 = d3 = 0), got alpha {DH_ALPHA}, a {DH_A}, d {DH_D}")


class IkSolutions(NamedTuple):
    """``q`` (N, 8, 6) [rad] per pose and branch; ``valid`` (N, 8): the branch exists and reproduces the
    pose to ``tol``; ``pose_error`` (N, 8): max abs entry of FK(q) - T (inf where the branch is absent)."""

    q: np.ndarray
    valid: np.ndarray
    pose_error: np.ndarray


def validate_poses(T: np.ndarray, name: str = "T_base_tcp") -> np.ndarray:
    """``T`` as float64 (N, 4, 4); raise ``InvalidPose`` naming the first non-finite or non-rigid pose."""
    return _checked(T, name)[0]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _checked(T: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``validate_poses``'s (N, 4, 4), and its entries as (4, 4, N)."""
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise InvalidPose(f"{name} must be (N, 4, 4) transforms, got shape {T.shape}")
    T = T.reshape(-1, 4, 4)
    if not np.isfinite(T).all():
        i = int(np.flatnonzero(~np.isfinite(T).all(axis=(1, 2)))[0])
        raise InvalidPose(f"{name}[{i}] is not finite: {T[i].tolist()}")
    Tc = np.ascontiguousarray(T.transpose(1, 2, 0))
    r0, r1, r2 = Tc[0, :3], Tc[1, :3], Tc[2, :3]  # the rotation's rows, (3, N)
    # |R R^T - I| entry by entry (R R^T is symmetric), and det R = r0 . (r1 x r2)
    err = np.abs(np.stack([_dot(r0, r0) - 1.0, _dot(r1, r1) - 1.0, _dot(r2, r2) - 1.0,
                           _dot(r0, r1), _dot(r0, r2), _dot(r1, r2)])).max(axis=0)
    det = (r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
           + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]))
    bad = (err > 1e-6) | (det < 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidPose(f"{name}[{i}] rotation is not orthonormal (|R R^T - I| = {err[i]:.2e})")
    return T, Tc


def _wrap(a: np.ndarray) -> np.ndarray:
    """``a`` by whole turns into [-pi, pi) (values already there unchanged)."""
    w = a - _TWO_PI * np.floor((a + np.pi) * (1.0 / _TWO_PI))
    w = np.where(w >= np.pi, w - _TWO_PI, w)  # rounding at the ends
    return np.where(w < -np.pi, w + _TWO_PI, w)


def ik_tcp(T_base_tcp: np.ndarray, tol: float = 1e-6, q6_free: float = 0.0) -> IkSolutions:
    """All IK branches for TCP poses ``T_base_tcp`` (4, 4) or (N, 4, 4)."""
    T, Tc = _checked(T_base_tcp, "T_base_tcp")
    n = len(T)
    # T06 = T_DH0_BASE T T_TCP_FLANGE as (4, 4, n): (4 x 4)(4 x 4n) and (4 x 4)(4 x n) products
    T06 = np.matmul(_T_TCP_FLANGE.T, (_T_DH0_BASE @ Tc.reshape(4, -1)).reshape(4, 4, n))
    R06, p06 = T06[:3, :3], T06[:3, 3]
    X, Y = R06[:, 0], R06[:, 1]
    p05 = p06 - _D6 * R06[:, 2]
    r = np.hypot(p05[0], p05[1])
    c1 = _D4 / np.maximum(r, _EPS)
    ok1 = np.abs(c1) <= 1.0
    phi = np.arccos(np.clip(c1, -1.0, 1.0))
    base = np.arctan2(p05[1], p05[0]) + np.pi / 2
    q1 = np.stack([base + phi, base - phi])  # (2, n)
    s1, c1_ = np.sin(q1), np.cos(q1)
    c5 = (p06[0] * s1 - p06[1] * c1_ - _D4) / _D6
    ok5 = np.abs(c5) <= 1.0 + 1e-12
    a5 = np.arccos(np.clip(c5, -1.0, 1.0))
    q5 = np.stack([a5, -a5], axis=1)  # (2, 2, n)
    sq5, cq5 = np.sin(q5), np.cos(q5)
    num = (-Y[0] * s1 + Y[1] * c1_)[:, None]
    den = (X[0] * s1 - X[1] * c1_)[:, None]
    singular = np.abs(sq5) < 1e-10
    safe = np.where(singular, 1.0, sq5)
    q6 = np.where(singular, q6_free, np.arctan2(num / safe, den / safe))
    sq6, cq6 = np.sin(q6), np.cos(q6)
    # T14 = inv(T01) T06 inv(T45 T56) = A B in closed form; only p13 = T14's translation - d4 its column 1,
    # and its entries [0, 0], [1, 0] are used. A's rows (entries (2, 1, n)), B's columns (2, 2, n).
    c1b, s1b = c1_[:, None], s1[:, None]
    A0 = [c1b * R06[0, j] + s1b * R06[1, j] for j in range(3)]
    A1 = [R06[2, j] for j in range(3)]
    A2 = [s1b * R06[0, j] - c1b * R06[1, j] for j in range(3)]
    Ap = (c1b * p06[0] + s1b * p06[1], p06[2] - _D1, s1b * p06[0] - c1b * p06[1])
    B0 = (cq5 * cq6, -cq5 * sq6, -sq5)
    # B's translation (d5 s6, d5 c6, -d6) - d4 B's column 1 (s5 c6, -s5 s6, c5)
    g = (_D5 * sq6 - _D4 * (sq5 * cq6), _D5 * cq6 + _D4 * (sq5 * sq6), -_D6 - _D4 * cq5)
    p13 = [_dot(Ai, g) + Api for Ai, Api in zip((A0, A1, A2), Ap, strict=True)]
    L2 = p13[0] ** 2 + p13[1] ** 2 + p13[2] ** 2
    c3 = (L2 - _A2 * _A2 - _A3 * _A3) / (2 * _A2 * _A3)
    ok3 = np.abs(c3) <= 1.0 + 1e-12
    a3_ = np.arccos(np.clip(c3, -1.0, 1.0))
    sa3 = np.sin(a3_)
    asn = np.arcsin(np.clip(_A3 * sa3 / np.maximum(np.sqrt(L2), _EPS), -1.0, 1.0))
    q2 = -np.arctan2(p13[1], -p13[0])[:, :, None] + np.stack([asn, -asn], axis=2)  # (2, 2, 2, n)
    q3 = np.stack([a3_, -a3_], axis=2)
    # Joints 2-4 are parallel: T14's rotation is Rz(q2 + q3 + q4) Rx(pi/2).
    q4 = np.arctan2(_dot(A1, B0), _dot(A0, B0))[:, :, None] - q2 - q3
    q1, q2, q3, q4, q5, q6 = (_wrap(a) for a in (q1, q2, q3, q4, q5, q6))
    q = np.empty((n, 8, 6))
    qv = q.reshape(n, 2, 2, 2, 6).transpose(4, 1, 2, 3, 0)  # a view: writes land in q
    qv[0], qv[1], qv[2], qv[3] = q1[:, None, None], q2, q3, q4
    qv[4], qv[5] = q5[:, :, None], q6[:, :, None]
    # FK of the returned angles; cos and sin of q1, q3, q5, q6 are those of the same angles a whole turn
    # apart at most (q3 = +/- a3_).
    cs3 = (np.cos(a3_)[:, :, None], np.stack([sa3, -sa3], axis=2))
    err = _tcp_errors((c1b[:, None], s1b[:, None]), q2, q3, cs3, q4, (cq5[:, :, None], sq5[:, :, None]),
                      (cq6[:, :, None], sq6[:, :, None]), Tc)
    exists = ((ok1 & ok5)[:, None] & ok3)[:, :, None]  # (2, 2, 1, n)
    exists = np.broadcast_to(exists, (2, 2, 2, n)).reshape(8, n)
    err = np.where(exists, err.reshape(8, n), np.inf)
    valid = exists & (err <= tol)
    return IkSolutions(q, np.ascontiguousarray(valid.T), np.ascontiguousarray(err.T))


def _lin(*terms):
    """Sum of a * b over the (a, b) ``terms``, a scalar 0 skipping its term and a scalar +-1 its product
    (0.0 for no term)."""
    out = None
    for a, b in terms:
        if not isinstance(a, np.ndarray):
            a, b = b, a
        if not isinstance(b, np.ndarray):
            if b == 0.0:
                continue
            t = a if b == 1.0 else -a if b == -1.0 else a * b
        else:
            t = a * b
        out = t if out is None else out + t
    return 0.0 if out is None else out


def _tcp_errors(cs1, q2, q3, cs3, q4, cs5, cs6, Tc: np.ndarray) -> np.ndarray:
    """Max abs entry of FK(q) - T, (2, 2, 2, n), for (cos, sin) of q1 (2, 1, 1, n), q3 (2, 2, 2, n), q5 and
    q6 (2, 2, 1, n), the angles q2, q3 and q4 (2, 2, 2, n) and the targets' entries ``Tc`` (4, 4, n).

    FK = T_BASE_DH0 T01 T14 T46 T_FLANGE_TCP; T14 = Rz(q2 + q3 + q4) Rx(pi/2) at (u, v, d4), u = a2 c2 +
    a3 c23, v = a2 s2 + a3 s23. With M = T_BASE_DH0 T01 (columns M0, M1, M2, origin Mp) and
    W = T46 T_FLANGE_TCP, entry (i, j < 3) is M0_i (C W0j + S W2j) + M1_i (S W0j - C W2j) + M2_i W1j, and
    the translation's M0_i (C Wp0 + S Wp2 + u) + M1_i (S Wp0 - C Wp2 + v) + M2_i (Wp1 + d4) + Mp_i.
    """
    c1, s1 = cs1
    c3, s3 = cs3
    c5, s5 = cs5
    c6, s6 = cs6
    M0 = [_lin((_RB[i, 0], c1), (_RB[i, 1], s1)) for i in range(3)]
    M2 = [_lin((_RB[i, 0], s1), (-_RB[i, 1], c1)) for i in range(3)]
    M1, Mp = _RB[:, 2], _RB[:, 2] * _D1 + _PB
    c2, s2 = np.cos(q2), np.sin(q2)
    c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
    q234 = q2 + q3
    q234 += q4
    C, S = np.cos(q234), np.sin(q234)
    uv = (_A2 * c2 + _A3 * c23, _A2 * s2 + _A3 * s23)
    R46 = ((c5 * c6, -c5 * s6, -s5), (s5 * c6, -s5 * s6, c5), (-s6, -c6, 0.0))
    p46 = (-s5 * _D6, c5 * _D6, _D5)
    W = [[_lin(*((R46[k][m], _RF[m, j]) for m in range(3))) for j in range(3)] for k in range(3)]
    Wp = [_lin(*((R46[k][m], _PF[m]) for m in range(3)), (p46[k], 1.0)) for k in range(3)]
    n = Tc.shape[-1]
    E = np.empty((12, 2, 2, 2, n))
    for j in range(4):
        w0, w1, w2 = (W[0][j], W[1][j], W[2][j]) if j < 3 else (Wp[0], Wp[1] + _D4, Wp[2])
        a = b = None
        for i in range(3):
            small = _lin((M2[i], w1), (-1.0, Tc[i, j])) + (Mp[i] if j == 3 else 0.0)  # (2, 2, 1, n) at most
            big = []
            if isinstance(M0[i], np.ndarray):
                if a is None:
                    a = _lin((C, w0), (S, w2)) + (uv[0] if j == 3 else 0.0)
                big.append((M0[i], a))
            if M1[i] != 0.0:
                if b is None:
                    b = _lin((S, w0), (C, -w2)) + (uv[1] if j == 3 else 0.0)
                big.append((M1[i], b))
            np.add(_lin(*big), small, out=E[3 * j + i])
    np.abs(E, out=E)
    err = E.max(axis=0)
    last = np.abs(Tc[3] - _LAST_ROW).max(axis=0)  # FK's last row is exactly (0, 0, 0, 1)
    if last.any():
        err = np.maximum(err, last)
    return err
