"""Closed-form IK: round trips, agreement with ur-analytic-ik, phi_s selection."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from common.errors import InvalidPose
from common.ik import ik_tcp
from common.kinematics import tcp_poses
from common.phi_s import nearest_turn, phi_s, select_min_phi_s
from common.robot import Q_LOWER, Q_UPPER, Q_WAIT, T_BASE_DH0, T_FLANGE_TCP
from common.se3 import inv


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


@pytest.fixture(scope="module")
def reachable():
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, size=(1000, 6))
    return q, tcp_poses(q)


def test_round_trip_contains_original(reachable):
    q, T = reachable
    sol = ik_tcp(T)
    d = np.abs(_wrap(sol.q - q[:, None])).max(axis=-1)
    d = np.where(sol.valid, d, np.inf)
    best = d.argmin(axis=1)
    assert d.min(axis=1).max() < 1e-7
    assert sol.pose_error[np.arange(len(q)), best].max() < 1e-9
    assert (sol.pose_error[sol.valid] < 1e-6).all()


def test_agrees_with_ur_analytic_ik(reachable):
    ur = pytest.importorskip("ur_analytic_ik")
    _, T = reachable
    sol = ik_tcp(T)
    T_dh0_flange = inv(T_BASE_DH0) @ T @ inv(T_FLANGE_TCP)
    for i in range(1000):
        ref = np.array(ur.ur5e.inverse_kinematics(np.ascontiguousarray(T_dh0_flange[i])))
        assert len(ref) > 0
        ours = sol.q[i][sol.valid[i]]
        for r in ref:  # every branch of theirs is one of ours
            assert np.abs(_wrap(ours - r)).max(axis=1).min() < 1e-6, (i, r)
        for o in ours:  # and every branch of ours is one of theirs
            assert np.abs(_wrap(ref - o)).max(axis=1).min() < 1e-6, (i, o)


def test_unreachable_pose_gives_no_branch():
    T = np.eye(4)
    T[:3, 3] = (2.0, 0.0, 0.5)
    sol = ik_tcp(T)
    assert not sol.valid.any()
    assert not select_min_phi_s(sol).ok.any()


def test_bad_poses_raise_naming_the_pose():
    T = np.tile(np.eye(4), (3, 1, 1))
    T[1, 0, 3] = np.nan
    with pytest.raises(InvalidPose, match=r"T_base_tcp\[1\]"):
        ik_tcp(T)
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(InvalidPose, match="orthonormal"):
        ik_tcp(T)


def test_nearest_turn_respects_limits():
    q = np.array([3.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    ref = np.array([-3.0, 0.0, -3.0, 0.0, 0.0, 0.0])
    moved, ok = nearest_turn(q, ref)
    assert ok
    assert moved[0] == pytest.approx(3.0 - 2 * np.pi)  # joint 1 may turn
    assert moved[2] == pytest.approx(3.0)  # the elbow (+-pi) may not


def test_min_phi_s_is_the_brute_force_minimum(reachable):
    _, T = reachable
    sol = ik_tcp(T[:200])
    sel = select_min_phi_s(sol)
    for i in range(200):
        best = np.inf
        for b in range(8):
            if not sol.valid[i, b]:
                continue
            choices = [[v + 2 * np.pi * k for k in range(-3, 4)
                        if Q_LOWER[j] <= v + 2 * np.pi * k <= Q_UPPER[j]] for j, v in enumerate(sol.q[i, b])]
            for combo in itertools.product(*choices):
                best = min(best, float(np.abs(np.array(combo) - Q_WAIT).sum()))
        assert sel.phi_s[i] == pytest.approx(best, abs=1e-9)
        if sel.ok[i]:
            assert phi_s(sel.q[i]) == pytest.approx(best, abs=1e-9)
            assert np.abs(tcp_poses(sel.q[i]) - T[i]).max() < 1e-9


def test_pose_error_is_the_fk_error_of_the_returned_angles(reachable):
    q, T = (a.copy() for a in reachable)
    rng = np.random.default_rng(5)
    T[:300, :3, 3] *= rng.uniform(0.5, 1.5, (300, 1))  # some branches absent, some far off
    T[300:310, 3, :3] = 1e-7  # a last row that is not exactly (0, 0, 0, 1) counts too
    q[::7, 4] = 0.0  # wrist singular: q6 is free
    T[::7] = tcp_poses(q[::7])
    sol = ik_tcp(T, q6_free=0.3)
    fk = np.abs(tcp_poses(sol.q) - T[:, None]).max(axis=(2, 3))
    present = np.isfinite(sol.pose_error)
    assert present.any() and not present.all()
    assert np.abs(sol.pose_error[present] - fk[present]).max() < 1e-12
    assert (sol.valid == (present & (fk <= 1e-6))).all()
    assert ((sol.q >= -np.pi) & (sol.q < np.pi)).all()
    assert sol.q.flags.c_contiguous and sol.valid.flags.c_contiguous and sol.pose_error.flags.c_contiguous
    singular = sol.valid[::7] & (np.abs(np.sin(sol.q[::7, :, 4])) < 1e-10)
    assert singular.any() and (sol.q[::7, :, 5][singular] == pytest.approx(0.3))
