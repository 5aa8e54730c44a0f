"""Scripted motions from ground truth (for tests and the bench, never for the cell): a top-down pick.

The TCP frame (``common.robot``): Z_E is the approach direction, the fingers close along Y_E, X_E lies along the
object's grasp axis. A top-down pick of a lying object: Z_E = -z of the base, X_E = the object's long axis
projected on the table, TCP at the object's centre (the axis lies at the TCP).
"""

from __future__ import annotations

import numpy as np

from common.ik import ik_tcp
from common.messages.sim import ExecuteRequest, GripperEvent
from common.robot import Q_LOWER, Q_UPPER

__all__ = ["pick_request", "tcp_ik", "top_down_grasp_pose"]


def top_down_grasp_pose(T_base_object: np.ndarray) -> np.ndarray:
    """T_base_tcp for a top-down grasp across the long axis at the object's centre."""
    axis = T_base_object[:3, 2].copy()
    axis[2] = 0.0
    if np.linalg.norm(axis) < 1e-6:
        axis = np.array([1.0, 0.0, 0.0])
    axis /= np.linalg.norm(axis)
    if axis[0] < 0:  # keep the wrist turn small: X_E forwards
        axis = -axis
    z = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([axis, np.cross(z, axis), z])
    T[:3, 3] = T_base_object[:3, 3]
    return T


def tcp_ik(T_base_tcp: np.ndarray, q_near: np.ndarray) -> np.ndarray:
    """Joints [rad] for a TCP pose: the closed-form branch (``common.ik``) nearest q_near, each joint taken
    at the 2 pi turn nearest q_near. Raises ValueError if the pose is out of reach."""
    sol = ik_tcp(np.asarray(T_base_tcp, dtype=float))
    q, valid = sol.q[0], sol.valid[0]
    if not valid.any():
        raise ValueError(f"TCP pose out of reach: {np.round(T_base_tcp[:3, 3], 3).tolist()}")
    q = q[valid]
    q = q_near + (q - q_near + np.pi) % (2 * np.pi) - np.pi
    q = np.clip(q, Q_LOWER, Q_UPPER)
    return q[int(np.argmin(np.abs(q - q_near).sum(axis=1)))]


def pick_request(q_now: np.ndarray, T_base_tcp: np.ndarray, target: str | None, approach_m: float = 0.12,
                 lift_m: float = 0.15, hold_s: float = 2.0, move_s: float = 2.0) -> ExecuteRequest:
    """From joints q_now [rad]: pre-grasp above -> grasp -> close -> lift -> hold for hold_s [s]."""
    T_pre, T_lift = T_base_tcp.copy(), T_base_tcp.copy()
    T_pre[2, 3] += approach_m
    T_lift[2, 3] += lift_m
    q_pre = tcp_ik(T_pre, q_now)
    q_grasp = tcp_ik(T_base_tcp, q_pre)
    q_lift = tcp_ik(T_lift, q_grasp)
    t = list(np.cumsum([0.0, move_s, 1.5, 0.8, 1.5]))
    qs = [q_now, q_pre, q_grasp, q_grasp, q_lift]
    if hold_s > 0:
        t.append(t[-1] + hold_s)
        qs.append(q_lift)
    qs = np.vstack(qs)
    return ExecuteRequest(times_s=tuple(float(x) for x in t), q_rad=qs, target=target, settle_s=0.0,
                          gripper=(GripperEvent(time_s=float(t[2]), command="close"),))
