"""Contract tests of the sim service through the bus: the real Zenoh bus (router on loopback) and the
in-memory bus. Scans on the true surfaces, a grasp that holds 2 s, contacts by name, bad specs named,
identical scans for the same spec and seed."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from common.bus_memory import MemoryBus
from common.errors import RemoteError
from common.kinematics import tcp_pose
from common.messages.sim import (
    ExecuteReply,
    ExecuteRequest,
    JointState,
    RenderReply,
    RenderRequest,
    ResetReply,
    ResetRequest,
    ScanReply,
    ScanRequest,
    Truth,
)
from common.se3 import inv, transform_points
from sim.config import SimConfig
from sim.scene import paper_scene
from sim.scripted import pick_request, top_down_grasp_pose
from sim.service import register


class Recorder:
    def __init__(self):
        self.items: list = []
        self.lock = threading.Lock()

    def __call__(self, msg) -> None:
        with self.lock:
            self.items.append(msg)


@pytest.fixture(params=["zenoh", "memory"])
def sim_bus(request):
    """(client bus, server bus) with the sim registered on the server."""
    if request.param == "memory":
        hub: dict = {}
        server, client = MemoryBus(hub, "sim"), MemoryBus(hub, "client")
    else:
        make_bus = request.getfixturevalue("make_bus")
        server, client = make_bus("sim"), make_bus("cell")
    register(server, SimConfig())
    server.announce("sim")
    client.wait_alive(["sim"], timeout_s=10)
    return client, server


def _obj(reply, name):
    return next(o for o in reply.objects if o.name == name)


def test_reset_scan_points_on_surfaces_with_origins(sim_bus):
    client, _ = sim_bus
    reset = client.call("sim/reset", ResetRequest(), ResetReply, timeout_s=30)
    assert reset.ok and reset.settled and {o.name for o in reset.objects} == {"cyl_left", "cyl_right", "cyl_top"}
    rep = client.call("sim/scan", ScanRequest(), ScanReply, timeout_s=30)
    assert rep.ok and rep.points.shape == rep.origins.shape and len(rep.points) == sum(rep.view_counts)
    sigma = paper_scene().lrf.sigma_m
    from common.parts import load_catalogue

    cat = load_catalogue()
    p = rep.points.astype(float)
    dist = np.abs(p[:, 2])  # the table top is z = 0
    for o in reset.objects:
        local = transform_points(inv(o.T_base_object.to_matrix()), p)
        dist = np.minimum(dist, np.abs(cat.get(o.model_id).signed_distance(local)))
    near = np.linalg.norm(p[:, :2] - [0.54, 0.0], axis=1) < 0.25  # the pile region: no walls there
    assert np.mean(dist[near] < 4 * sigma) > 0.999
    assert np.all(np.linalg.norm(rep.origins - rep.points, axis=1) > 0.05)


def test_same_spec_and_seed_identical_scans(sim_bus):
    client, _ = sim_bus
    spec = paper_scene(seed=11)
    scans = []
    for _ in range(2):
        assert client.call("sim/reset", ResetRequest(scene=spec), ResetReply, timeout_s=30).ok
        scans.append(client.call("sim/scan", ScanRequest(viewpoints=("up", "left")), ScanReply, timeout_s=30))
    assert np.array_equal(scans[0].points, scans[1].points)
    assert np.array_equal(scans[0].origins, scans[1].origins)


def test_bad_scene_spec_gets_an_error_naming_the_field(sim_bus):
    client, _ = sim_bus
    raw = json.loads(ResetRequest(scene=paper_scene()).model_dump_json())
    raw["scene"]["lrf"]["sigma_m"] = -0.5
    ok, payload = client.call_raw("sim/reset", json.dumps(raw).encode(), timeout_s=30)
    assert not ok and "scene.lrf.sigma_m" in payload.decode()
    raw["scene"]["lrf"]["sigma_m"] = 0.003
    raw["scene"]["objects"][2]["model_id"] = "teapot"
    rep = client.call("sim/reset", ResetRequest.model_validate(raw), ResetReply, timeout_s=30)
    assert not rep.ok and "scene.objects.2.model_id" in rep.reason and "teapot" in rep.reason
    with pytest.raises(RemoteError):  # times not increasing: a contract violation
        client.call("sim/execute", ExecuteRequest.model_construct(times_s=(1.0, 0.5), q_rad=np.zeros((2, 6))),
                    ExecuteReply, timeout_s=30)
    assert client.call("sim/reset", ResetRequest(), ResetReply, timeout_s=30).ok  # still serving


def test_grasp_lifts_and_holds_2s_with_streams(sim_bus):
    client, _ = sim_bus
    states, truths = Recorder(), Recorder()
    client.subscribe("sim/joint_state", JointState, states)
    client.subscribe("sim/truth", Truth, truths)
    reset = client.call("sim/reset", ResetRequest(), ResetReply, timeout_s=30)
    q0 = np.asarray(states.items[-1].q_rad) if states.items else None
    from common.robot import Q_WAIT

    q0 = Q_WAIT if q0 is None else q0
    T = _obj(reset, "cyl_top").T_base_object.to_matrix()
    pick = pick_request(q0, top_down_grasp_pose(T), "cyl_top", hold_s=0.0)
    r1 = client.call("sim/execute", pick, ExecuteReply, timeout_s=60)
    assert r1.ok and r1.completed and r1.held == "cyl_top" and r1.lifted_m > 0.12, r1
    assert not [c for c in r1.contacts if c.other != "cyl_top"]
    q = np.asarray(r1.q_final_rad)
    hold = ExecuteRequest(times_s=(0.0, 2.0), q_rad=np.vstack([q, q]), target="cyl_top", settle_s=0.0)
    r2 = client.call("sim/execute", hold, ExecuteReply, timeout_s=60)
    assert r2.ok and r2.held == "cyl_top"
    rel = [inv(tcp_pose(np.asarray(r.q_final_rad))) @ _obj(r, "cyl_top").T_base_object.to_matrix()
           for r in (r1, r2)]
    assert np.linalg.norm(rel[1][:3, 3] - rel[0][:3, 3]) < 0.002
    n_states = len(states.items)
    assert n_states > 50 * (r1.duration_s + r2.duration_s) * 0.9
    assert any(t.held == "cyl_top" for t in truths.items)


def test_hand_driven_into_a_neighbour_reports_the_contact(sim_bus):
    client, _ = sim_bus
    reset = client.call("sim/reset", ResetRequest(), ResetReply, timeout_s=30)
    from common.robot import Q_WAIT

    G = top_down_grasp_pose(_obj(reset, "cyl_left").T_base_object.to_matrix())
    G[:3, :2] = G[:3, [1, 0]] * np.array([1, -1])  # fingers along the axis: they land on the cylinder
    G[2, 3] -= 0.015
    rep = client.call("sim/execute", pick_request(Q_WAIT, G, "cyl_top", hold_s=0.1), ExecuteReply, timeout_s=60)
    assert any(c.other == "cyl_left" and c.robot_part.startswith("finger") for c in rep.contacts), rep.contacts


def test_render_png_or_reason(sim_bus):
    client, _ = sim_bus
    rep = client.call("sim/render", RenderRequest(width=160, height=120), RenderReply, timeout_s=60)
    if rep.ok:
        import base64

        assert base64.b64decode(rep.png_b64)[:8] == b"\x89PNG\r\n\x1a\n"
    else:
        assert "GL" in rep.reason or "egl" in rep.reason
