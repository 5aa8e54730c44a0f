"""Time-optimal motions (services.path.motion): TOPP-RA timing within the joint limits as the executor and the
schema measure them, corners blended (and checked), a scan sweep's TCP speed bound, whole plans rest to rest at
every part the cell executes."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from common.kinematics import tcp_poses
from common.messages.limits import joint_motion_problem
from common.robot import ACC_LIMITS, Q_WAIT, VEL_LIMITS
from services.cell.trajectory import split_pick_place
from services.path.config import PathConfig
from services.path.core import plan_path
from services.path.inputs import default_catalogue
from services.path.motion import Piece, blend_pieces, time_path
from services.path.scenarios import paper_objects, scenario_request
from services.path.segments import densify
from services.path.timing import limit_use, time_polyline

V, A = VEL_LIMITS * 0.6, ACC_LIMITS


class _Result(NamedTuple):
    collides: bool
    n_checked: int


class _Refuse:
    """A checker that refuses every configuration whose first joint is past ``q1`` [rad]."""

    def __init__(self, q1: float):
        self.q1 = q1

    def check_many(self, Q):
        return _Result(bool((np.asarray(Q)[:, 0] > self.q1).any()), len(Q))


def _corner(d1, d2):
    a = densify(Q_WAIT, Q_WAIT + np.array(d1), 0.03, 0.01)
    b = densify(a[-1], a[-1] + np.array(d2), 0.03, 0.01)
    return a, b


@pytest.mark.parametrize("dq", [[1.0, 0.3, -0.5, 0.2, 0.1, 2.0], [0.02, 0, 0, 0, 0, 0], [2.5, 0, 0, 0, 0, 0]])
def test_a_leg_is_timed_within_the_limits_rest_to_rest_and_no_slower_than_the_trapezoid(dq):
    Q = densify(Q_WAIT, Q_WAIT + np.array(dq), 0.03, 0.01)
    timed = time_path(Q, V, A, 0.01)
    use = limit_use(timed.times, timed.q, V, A)
    assert use.velocity <= 1.0 + 1e-6 and use.acceleration <= 1.0 + 1e-6
    np.testing.assert_allclose(timed.q[0], Q[0], atol=1e-9)
    np.testing.assert_allclose(timed.q[-1], Q[-1], atol=1e-9)
    assert joint_motion_problem(timed.times, timed.q) is None
    # TOPP-RA runs at 0.97 of the limits (its collocation holds them at grid points only): a move at the
    # speed limit is up to 1 / 0.97 slower than the trapezoid at the limits
    assert timed.times[-1] <= time_polyline(Q, V, A)[-1] / 0.97 * 1.005


def test_a_blended_corner_is_one_motion_that_cuts_the_vertex_and_saves_time():
    a, b = _corner([0.8, 0, 0, 0, 0, 0], [0, 0.8, 0, 0, 0, 0])
    stretches = blend_pieces([Piece(a), Piece(b)], 0.2)
    assert len(stretches) == 1 and stretches[0].n_blended == 1
    Q = stretches[0].q
    dist = np.linalg.norm(Q - a[-1], axis=1).min()
    assert 0.02 < dist < 0.2  # passes by the vertex, not through it
    blended = time_path(Q, V, A, 0.01, stretches[0].caps, stretches[0].marks)
    stop = time_path(a, V, A).times[-1] + time_path(b, V, A).times[-1]
    # a right angle in joint space: the joints change over anyway (the stop costs less at 5 rad/s^2 than at 1.4)
    assert blended.times[-1] < 0.97 * stop
    assert limit_use(blended.times, blended.q, V, A).acceleration <= 1.0 + 1e-6
    # the marks: where the first piece ends (the blend's middle) and where the second does, in order
    assert len(blended.mark_times) == 2 and np.all(np.diff(blended.mark_times) > 0)


def test_a_blend_the_checker_refuses_is_a_stop_at_the_corner():
    a, b = _corner([0.8, 0, 0, 0, 0, 0], [0, 0.8, 0, 0, 0, 0])
    # the blend starts before the vertex in joint 1: refuse anything short of the vertex with joint 2 moved
    guard = _Refuse(float(a[-1][0]) - 1e-6)
    stretches = blend_pieces([Piece(a, (guard,)), Piece(b, (guard,))], 0.2)
    # the blend's start lies before q1's end but every blend sample past it is refused: shrunk, then a stop
    assert len(stretches) == 2 or stretches[0].n_blended == 0
    np.testing.assert_allclose(stretches[-1].q[-1], b[-1])


def test_a_sweep_keeps_its_tcp_speed_bound():
    Q = densify(Q_WAIT, Q_WAIT + np.array([0.0, 0.0, 0.0, 0.6, 0.0, 0.0]), 0.03, 0.01)
    free = time_path(Q, V, A, 0.01)
    capped = time_path(Q, V, A, 0.01, np.full(len(Q), 0.05))
    p = tcp_poses(capped.q)[:, :3, 3]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(capped.times)
    assert speed.max() <= 0.05 * 1.05
    assert capped.times[-1] > free.times[-1]


def test_a_whole_plan_is_within_the_limits_and_every_executed_part_starts_and_ends_at_rest():
    cat = default_catalogue()
    cfg = PathConfig()
    reply = plan_path(scenario_request(paper_objects(), "cyl_top", cat), cfg, cat)
    assert reply.ok, reply.reason
    names = [s.name for s in reply.segments]
    assert names == ["to_pregrasp", "approach", "close", "lift", "to_place", "open", "retreat", "to_wait"]
    t = np.asarray(reply.times_s)
    assert joint_motion_problem(t, np.asarray(reply.q_rad)) is None
    assert all(s.t_end_s >= s.t_start_s for s in reply.segments)
    assert all(a.t_end_s <= b.t_start_s + 1e-6 for a, b in zip(reply.segments, reply.segments[1:], strict=False))
    # blends: fewer stops than segments (to_pregrasp into the approach, the lift into to_place, the retreat
    # into to_wait), yet every part the cell executes is checked from rest to rest by the schema
    for part in split_pick_place(reply):
        assert joint_motion_problem(np.asarray(part.times_s), np.asarray(part.q_rad)) is None
    close = next(s for s in reply.segments if s.name == "close")
    assert close.t_end_s - close.t_start_s == pytest.approx(cfg.gripper_close_s)
