"""``python -m sim`` as a real process on the test router; and the paper's three picks in turn."""

from __future__ import annotations

import signal

import numpy as np

from common.messages.sim import (
    ExecuteRequest,
    GripperEvent,
    ResetReply,
    ResetRequest,
    ScanReply,
    ScanRequest,
)
from common.robot import Q_WAIT
from conftest import run_module
from sim.core import SimCore
from sim.scripted import pick_request, tcp_ik, top_down_grasp_pose


def test_python_m_sim_serves_and_stops_cleanly(router, namespace, make_bus, service_env):
    proc = run_module("sim", "--router", router, "--namespace", namespace, env=service_env)
    try:
        client = make_bus("cell")
        client.wait_alive(["sim"], timeout_s=60)
        assert client.call("sim/reset", ResetRequest(), ResetReply, timeout_s=30).ok
        rep = client.call("sim/scan", ScanRequest(viewpoints=("up",)), ScanReply, timeout_s=30)
        assert rep.ok and len(rep.points) > 1000
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out


def _place_request(q_now: np.ndarray, drop_xy, z_m: float = 0.25) -> ExecuteRequest:
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # pointing down
    T[:3, 3] = (drop_xy[0], drop_xy[1], z_m)
    q = tcp_ik(T, q_now)
    back = tcp_ik(np.array([[1, 0, 0, 0.40], [0, -1, 0, 0.0], [0, 0, -1, 0.35], [0, 0, 0, 1.0]]), q)
    return ExecuteRequest(times_s=(0.0, 2.5, 3.3, 5.0), q_rad=np.vstack([q_now, q, q, back]), settle_s=0.2,
                          gripper=(GripperEvent(time_s=2.6, command="open"),))


def test_all_three_paper_cylinders_can_be_picked_in_turn():
    core = SimCore()
    w = core.world
    drop = core.world.scene.dropoff.center_xy_m
    q = Q_WAIT
    for name in ("cyl_top", "cyl_left", "cyl_right"):
        T = w.object_poses()[w.object_index(name)]
        rep = core.execute(pick_request(q, top_down_grasp_pose(T), name, hold_s=0.5))
        assert rep.ok and rep.held == name and rep.lifted_m > 0.1, (name, rep.reason, rep.held)
        others = [c for c in rep.contacts if c.other != name]
        assert not others, (name, others)
        rep = core.execute(_place_request(np.asarray(rep.q_final_rad), drop))
        assert rep.ok and rep.held is None, (name, rep.reason)
        q = np.asarray(rep.q_final_rad)
        P = w.object_poses()[w.object_index(name)]
        assert np.linalg.norm(P[:2, 3] - drop) < 0.15, (name, P[:3, 3])
