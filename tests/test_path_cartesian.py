"""Straight TCP lines through IK continuity."""

from __future__ import annotations

import numpy as np

from common.kinematics import tcp_poses
from common.robot import Q_WAIT
from services.path.cartesian import straight_line
from services.path.inputs import ik_branches


def test_the_tcp_follows_the_line_with_fixed_orientation():
    T0 = tcp_poses(Q_WAIT)
    d = np.array([0.3, 0.4, -1.0]) / np.linalg.norm([0.3, 0.4, -1.0])
    line = straight_line(Q_WAIT, T0, d, 0.2, 0.005, 0.2)
    assert line.ok and len(line.q) == 41
    T = tcp_poses(line.q)
    expect = T0[:3, 3] + np.linspace(0, 0.2, 41)[:, None] * d
    np.testing.assert_allclose(T[:, :3, 3], expect, atol=1e-9)
    np.testing.assert_allclose(T[:, :3, :3], np.broadcast_to(T0[:3, :3], (41, 3, 3)), atol=1e-9)
    assert np.abs(np.diff(line.q, axis=0)).max() < 0.05


def test_branch_fast_path_equals_the_sample_by_sample_path():
    T0 = tcp_poses(Q_WAIT)
    b = ik_branches(T0, Q_WAIT)[0][0]
    fast = straight_line(Q_WAIT, T0, np.array([0, 0, -1.0]), 0.25, 0.005, 0.2, b)
    slow = straight_line(Q_WAIT, T0, np.array([0, 0, -1.0]), 0.25, 0.005, 0.2)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-9)


def test_out_of_reach_line_stops_with_a_reason():
    T0 = tcp_poses(Q_WAIT)
    line = straight_line(Q_WAIT, T0, np.array([1.0, 0, 0]), 1.5, 0.01, 0.2)
    assert not line.ok and "along the line" in line.reason
