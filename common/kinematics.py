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
    if q.ndim == 1:  # one configuration (a collision check's): plain floats, no array temporaries
        if math.isfinite(sum(q.tolist())):  # a finite sum has only finite terms
            return q
    elif np.isfinite(q).all():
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


_CA = np.where(np.abs(np.cos(DH_ALPHA)) < 1e-15, 0.0, np.cos(DH_ALPHA))
_SA = np.sin(DH_ALPHA)


def _scaled_sum(terms):
    """Sum of c * v over (c, v) ``terms`` with constant c: c = 0 skips a term and c = 1 its product (the same
    values as the full sum); None for no term."""
    out = None
    for c, v in terms:
        if c == 0.0:
            continue
        t = v if c == 1.0 else -v if c == -1.0 else c * v
        out = t if out is None else out + t
    return out


def _dh_columns(q: np.ndarray, T_after: np.ndarray | None = None) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """(lead shape, [x, y, z, p]): the top 3 rows of T_base_flange @ ``T_after`` by column, each (3, M)."""
    q = validate_q(q)
    lead = q.shape[:-1]
    qT = q.reshape(-1, 6).T  # (6, M): row-wise arithmetic is much faster than on (M, 3) columns
    c, s = np.cos(qT), np.sin(qT)
    m = qT.shape[1]
    # Columns of the top 3 rows, each (3, M), chained as T <- T Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); zero
    # offsets and alpha in {0, +-pi/2} skip their (exact) no-op products.
    x, y, z, p = (np.repeat(T_BASE_DH0[:3, k, None], m, axis=1) for k in range(4))
    for i in range(6):
        ci, si = c[i], s[i]
        x, y = ci * x + si * y, ci * y - si * x
        p = _scaled_sum(((1.0, p), (DH_D[i], z), (DH_A[i], x)))
        if _SA[i] != 0.0:
            y, z = _scaled_sum(((_CA[i], y), (_SA[i], z))), _scaled_sum(((_CA[i], z), (-_SA[i], y)))
    cols = [x, y, z, p]
    if T_after is not None:  # T <- T T_after, column by column
        cols = [_scaled_sum([(T_after[r, k], cols[r]) for r in range(3)] + [(float(k == 3), p)]) for k in range(4)]
        cols = [np.zeros((3, m)) if col is None else col for col in cols]
    return lead, cols


def _assemble(lead: tuple[int, ...], cols: list[np.ndarray]) -> np.ndarray:
    m = cols[0].shape[1]
    out = np.empty((m, 4, 4))
    v = out.reshape(m, 16).T  # (16, M), a view: row 4 i + k is entry (i, k)
    v[:12] = np.stack(cols, axis=1).reshape(12, m)
    v[12:15] = 0.0
    v[15] = 1.0
    return out.reshape(*lead, 4, 4)


def dh_flange_poses(q: np.ndarray) -> np.ndarray:
    """T_base_flange (..., 4, 4) from the DH table, batched over ``q`` (..., 6) [rad]."""
    return _assemble(*_dh_columns(q))


def tcp_poses(q: np.ndarray) -> np.ndarray:
    """T_base_tcp (..., 4, 4) from the DH table, batched over ``q`` (..., 6) [rad]."""
    return _assemble(*_dh_columns(q, T_FLANGE_TCP))


def lrf_poses(q: np.ndarray) -> np.ndarray:
    """T_base_lrf (..., 4, 4) from the DH table, batched."""
    return _assemble(*_dh_columns(q, T_FLANGE_LRF))
