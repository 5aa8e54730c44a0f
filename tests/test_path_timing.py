"""Time parametrisation: synchronised trapezoids within the scaled joint limits."""

from __future__ import annotations

import numpy as np
import pytest

from common.kinematics import tcp_poses
from common.robot import ACC_LIMITS, Q_WAIT, VEL_LIMITS
from services.path.cartesian import straight_line
from services.path.segments import densify
from services.path.timing import limit_use, time_polyline

V, A = VEL_LIMITS * 0.5, ACC_LIMITS * 0.5


@pytest.mark.parametrize("dq", [[1.0, 0.3, -0.5, 0.2, 0.1, 2.0], [0.01, 0, 0, 0, 0, 0], [3.0, 0, 0, 0, 0, 0]])
def test_joint_legs_stay_within_the_limits(dq):
    Q = densify(Q_WAIT, Q_WAIT + np.array(dq), 0.03, 0.01)
    t = time_polyline(Q, V, A)
    assert np.all(np.diff(t) > 0)
    use = limit_use(t, Q, V, A)
    assert use.velocity <= 1 + 1e-6 and use.acceleration <= 1 + 1e-6


def test_long_leg_reaches_cruise_speed_and_joints_are_synchronised():
    Q = densify(Q_WAIT, Q_WAIT + np.array([5.0, 2.5, 0, 0, 0, 0]), 0.03, 0.01)
    t = time_polyline(Q, V, A)
    v = np.diff(Q, axis=0) / np.diff(t)[:, None]
    assert np.abs(v[:, 0]).max() == pytest.approx(V[0], rel=0.02)  # the slowest joint sets the pace
    ratio = v[:, 1] / v[:, 0]  # every joint moves in proportion: they start and stop together
    np.testing.assert_allclose(ratio, 0.5, atol=1e-9)


def test_cartesian_line_with_curvature_is_stretched_into_the_limits():
    line = straight_line(Q_WAIT, tcp_poses(Q_WAIT), np.array([0.0, 0.0, -1.0]), 0.3, 0.005, 0.2, 2)
    assert line.ok
    t = time_polyline(line.q, V, A)
    use = limit_use(t, line.q, V, A)
    assert use.velocity <= 1 + 1e-6 and use.acceleration <= 1 + 1e-6
