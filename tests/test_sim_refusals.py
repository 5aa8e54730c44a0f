"""The sim refuses what it cannot execute, with the arm unmoved: NaN, Inf, waypoints past the joint ranges,
joint velocity or acceleration past the UR5e's limits (the schema's error reply names the field over the bus; the
core refuses the same when a caller skips the schema); a protective stop holds until the cell clears it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.messages.sim import (
    ClearStopReply,
    ClearStopRequest,
    ExecuteReply,
    ExecuteRequest,
    JointState,
    ResetReply,
    ResetRequest,
)
from common.robot import ACC_LIMITS, Q_UPPER, Q_WAIT, VEL_LIMITS
from sim.config import SimConfig
from sim.core import SimCore
from sim.scripted import pick_request
from sim.service import register


def _hold(q, seconds=1.0):
    return np.vstack([q, q]).astype(np.float32), (0.0, seconds)


def _bad_trajectories() -> dict[str, tuple[tuple[float, ...], np.ndarray, str]]:
    """name -> (times, waypoints, words the refusal must name)."""
    q0 = np.asarray(Q_WAIT, dtype=float)
    nan = np.vstack([q0, q0, q0])
    nan[1, 2] = np.nan
    inf = np.vstack([q0, q0, q0])
    inf[2, 0] = np.inf
    past = np.vstack([q0, q0])
    past[1, 2] = Q_UPPER[2] + 0.2  # the elbow past +pi
    fast = np.vstack([q0, q0 + np.array([0, 0, 0, 0, 0, VEL_LIMITS[5] * 0.5 * 1.2])])  # 1.2x the limit over 0.5 s
    # within the velocity limit, but from rest to 0.9 x v_max in 0.25 s: far past 1.4 rad/s^2
    jerk = np.vstack([q0, q0 + np.array([0.9 * VEL_LIMITS[0] * 0.25, 0, 0, 0, 0, 0])])
    return {"nan": ((0.0, 1.0, 2.0), nan, "not finite"), "inf": ((0.0, 1.0, 2.0), inf, "not finite"),
            "past_range": ((0.0, 3.0), past, "elbow_joint"),
            "too_fast": ((0.0, 0.5), fast, "wrist_3_joint moves at"),
            "too_sudden": ((0.0, 0.25), jerk, "accelerates at")}


@pytest.mark.parametrize("case", list(_bad_trajectories()))
def test_the_core_refuses_with_the_arm_unmoved_and_completed_false(case):
    core = SimCore()
    q_before = core.world.robot.q
    t, q, words = _bad_trajectories()[case]
    with pytest.raises(ValueError, match="q_rad"):  # the schema refuses it, naming the field
        ExecuteRequest(times_s=t, q_rad=q.astype(np.float32))
    rep = core.execute(ExecuteRequest.model_construct(times_s=t, q_rad=q.astype(np.float32), gripper=(),
                                                      target=None, target_pose=None, settle_s=0.3))
    assert not rep.ok and not rep.completed and words in rep.reason and "q_rad" in rep.reason, rep.reason
    assert rep.duration_s == 0.0 and np.array_equal(core.world.robot.q, q_before)
    assert not rep.stopped  # a refusal is not a stop: the next valid motion runs
    q_hold, t_hold = _hold(q_before)
    assert core.execute(ExecuteRequest(times_s=t_hold, q_rad=q_hold)).completed


def test_limits_allow_what_the_planner_makes():
    q0 = np.asarray(Q_WAIT, dtype=float)
    # a rest-to-rest move accelerating at 90 % of the limit (a trapezoid sampled every 10 ms) passes
    a, v_peak = 0.9 * ACC_LIMITS[0], 0.8
    T_acc = v_peak / a
    t = np.arange(0.0, 2 * T_acc + 0.5 + 1e-9, 0.01)
    v = v_peak * np.clip(np.minimum(t, t[-1] - t) / T_acc, 0, 1)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 * np.diff(t))])
    q = np.tile(q0, (len(t), 1))
    q[:, 0] += x
    ExecuteRequest(times_s=tuple(t), q_rad=q.astype(np.float32))


@pytest.fixture
def sim_pair(make_bus):
    server, cell = make_bus("sim"), make_bus("cell")
    core = register(server, SimConfig())
    server.announce("sim")
    cell.wait_alive(["sim"], timeout_s=10)
    return core, cell


@pytest.mark.parametrize("case", list(_bad_trajectories()))
def test_over_the_bus_each_gets_an_error_reply_naming_the_field_and_the_arm_stays(sim_pair, case):
    core, cell = sim_pair
    states: list[JointState] = []
    cell.subscribe("sim/joint_state", JointState, states.append)
    q_before = core.world.robot.q
    t, q, _ = _bad_trajectories()[case]
    bad = ExecuteRequest.model_construct(times_s=t, q_rad=q.astype(np.float32), gripper=(), target=None,
                                         target_pose=None, settle_s=0.3)
    body = bad.model_dump_json()
    if case in ("nan", "inf"):  # JSON has no NaN: what a sender would write is a float32 array holding one
        assert json.loads(body)["q_rad"]["data"]
    ok, payload = cell.call_raw("sim/execute", body.encode(), timeout_s=30)
    err = json.loads(payload)
    assert not ok and err["kind"] == "invalid" and "q_rad" in err["error"], err
    assert np.array_equal(core.world.robot.q, q_before) and not states  # nothing moved, nothing streamed


def test_a_protective_stop_holds_until_the_cell_clears_it(sim_pair):
    core, cell = sim_pair
    G = np.eye(4)
    G[:3, :3] = np.diag([1.0, -1.0, -1.0])
    G[:3, 3] = (0.40, -0.25, -0.06)  # 6 cm below the table top
    stop = cell.call("sim/execute", pick_request(core.world.robot.q, G, None, hold_s=0.5), ExecuteReply, 60)
    assert not stop.ok and not stop.completed and stop.stopped and "protective stop" in stop.reason
    q_stop = np.asarray(stop.q_final_rad)
    q, t = _hold(q_stop)
    refused = cell.call("sim/execute", ExecuteRequest(times_s=t, q_rad=q), ExecuteReply, 60)
    assert not refused.ok and not refused.completed and refused.stopped
    assert "protective stop in effect" in refused.reason and "sim/clear_stop" in refused.reason
    assert refused.duration_s == 0.0 and np.allclose(core.world.robot.q, q_stop)
    cleared = cell.call("sim/clear_stop", ClearStopRequest(reason="test: backing out"), ClearStopReply, 10)
    assert cleared.cleared and "protective stop" in cleared.stop_reason
    again = cell.call("sim/execute", ExecuteRequest(times_s=t, q_rad=q), ExecuteReply, 60)
    assert again.ok and again.completed and not again.stopped
    assert not cell.call("sim/clear_stop", ClearStopRequest(reason="nothing to clear"), ClearStopReply, 10).cleared


def test_a_reset_is_a_new_world_without_the_stop(sim_pair):
    core, cell = sim_pair
    G = np.eye(4)
    G[:3, :3] = np.diag([1.0, -1.0, -1.0])
    G[:3, 3] = (0.40, -0.25, -0.06)
    assert cell.call("sim/execute", pick_request(core.world.robot.q, G, None, hold_s=0.5), ExecuteReply, 60).stopped
    assert cell.call("sim/reset", ResetRequest(), ResetReply, 60).ok
    q, t = _hold(core.world.robot.q)
    assert cell.call("sim/execute", ExecuteRequest(times_s=t, q_rad=q), ExecuteReply, 60).completed
