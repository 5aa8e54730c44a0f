"""The scan's arm motions (sim.motion): rest to rest within the joint limits the schema checks, a sweep at one
solved line a period at its cruise."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.limits import joint_motion_problem
from common.robot import Q_WAIT
from sim.motion import SCAN_ACC_RAD_S2, move_times, rest_to_rest, sweep_trajectory


@pytest.mark.parametrize("dq", [[0.3, 0, 0, 0, 0, 0], [2.5, -1.0, 0.3, 0, 0, 0.1], [1e-3, 0, 0, 0, 0, 0]])
def test_a_move_is_rest_to_rest_within_the_limits_and_synchronised(dq):
    t, q = rest_to_rest(Q_WAIT, Q_WAIT + np.array(dq))
    assert joint_motion_problem(t, q) is None
    np.testing.assert_allclose(q[0], Q_WAIT)
    np.testing.assert_allclose(q[-1], Q_WAIT + np.array(dq), atol=1e-12)
    assert t[-1] == pytest.approx(move_times(np.array(dq)))
    share = (q - Q_WAIT) / np.where(np.array(dq) == 0, 1, dq)  # every moving joint the same share of its move
    moving = np.flatnonzero(np.array(dq))
    np.testing.assert_allclose(share[:, moving], share[:, moving[:1]].repeat(len(moving), axis=1), atol=1e-9)


def test_a_triangular_move_takes_twice_the_root_of_its_distance_over_the_acceleration():
    assert move_times(np.array([0.5, 0, 0, 0, 0, 0])) == pytest.approx(2 * np.sqrt(0.5 / SCAN_ACC_RAD_S2[0]))


def test_a_sweep_passes_its_lines_one_a_period_at_the_cruise():
    nod = np.array([0, 0, 0, 0.3, 0, 0])
    lines = np.linspace(Q_WAIT - nod, Q_WAIT + nod, 60)
    t, q, t_lines = sweep_trajectory(lines, 0.025)
    assert joint_motion_problem(t, q) is None
    np.testing.assert_allclose(q[0], lines[0])
    np.testing.assert_allclose(q[-1], lines[-1])
    np.testing.assert_allclose(np.diff(t_lines), 0.025)
    v = np.abs(np.diff(q[:, 3]) / np.diff(t))
    assert v.max() == pytest.approx(0.6 / 59 / 0.025, rel=0.02)  # the designed line spacing at the cruise
    assert len(t_lines) > 60  # the ramps add lines
