"""The clearing bench's servo-tracking figure, from a recording of real sim motions: the arm follows motions
timed at the UR5e's joint speed and Universal Robots' MoveIt acceleration limit (5 rad/s^2) well inside its
protective stop."""

from __future__ import annotations

import numpy as np

from common.messages.limits import joint_motion_problem
from common.messages.sim import ExecuteRequest
from common.robot import ACC_LIMITS, Q_WAIT, VEL_LIMITS
from services.cell.bench import tracking_figures
from services.recorder.writer import McapSessionWriter
from sim.core import SimCore
from sim.motion import rest_to_rest


def test_the_sim_tracks_motions_at_the_limits_and_the_bench_reports_the_worst(tmp_path):
    core = SimCore()
    q0 = np.asarray(Q_WAIT, dtype=float)
    w = McapSessionWriter(tmp_path / "s.mcap")
    replies = []
    for i, dq in enumerate(([1.5, 0.5, -1.0, 0.8, 0.6, 1.0], [-1.5, -0.5, 1.0, -0.8, -0.6, -1.0])):
        q_from = np.asarray(core.world.robot.q, dtype=float)
        t, q = rest_to_rest(q_from, q_from + np.array(dq), vmax=VEL_LIMITS * 0.97, amax=ACC_LIMITS * 0.97)
        assert joint_motion_problem(t, q) is None and ACC_LIMITS[0] == 5.0
        req = ExecuteRequest(request_id=f"r{i}", times_s=tuple(t), q_rad=q.astype(np.float32), settle_s=0.1)
        rep = core.execute(req).model_copy(update={"request_id": f"r{i}"})
        assert rep.ok and rep.completed, rep.reason
        replies.append(rep.tracking_error_max_rad)
        w.put("binpick/tap/sim/execute/request", "binpick.ExecuteRequest", req.model_dump_json().encode())
        w.put("binpick/tap/sim/execute/reply", "binpick.ExecuteReply", rep.model_dump_json().encode())
    w.close()
    assert np.abs(core.world.robot.q - q0).max() < 0.01
    f = tracking_figures(tmp_path)
    assert f["motions"] == 2 and f["tracking_error_max_rad"] == max(replies)
    assert 0.0 < f["tracking_error_max_rad"] < 0.03  # the protective stop is 0.15 rad
