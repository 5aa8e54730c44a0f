"""The grasp service's contract, over the in-memory bus and the real Zenoh bus: typed replies with the
request id, expected failures as ok=false, malformed and invalid payloads as error replies (a NaN pose
among them), taps published, and the service serving on."""

from __future__ import annotations

import json

import pytest

from common.bus_memory import MemoryBus
from common.messages.grasp import GraspReply
from services.grasp.config import GraspConfig
from services.grasp.scenes import lying, request
from services.grasp.service import KEY, register

TARGET = ("t", "cylinder", lying(0.54, 0.0, 0.03))


@pytest.fixture(params=["memory", "zenoh"])
def grasp_bus(request):
    """(client bus, server bus) with the grasp service registered on the server."""
    if request.param == "memory":
        hub: dict = {}
        server, client = MemoryBus(hub, "grasp"), MemoryBus(hub, "client")
    else:
        make_bus = request.getfixturevalue("make_bus")
        server, client = make_bus("grasp"), make_bus("cell")
    register(server, GraspConfig())
    server.announce("grasp")
    client.wait_alive(["grasp"], timeout_s=10)
    return client, server


def test_valid_request_gets_a_typed_reply_with_its_id_and_taps(grasp_bus):
    client, _ = grasp_bus
    taps: list = []
    client.subscribe_raw("tap/grasp/plan/**", taps.append)
    req = request("t", [TARGET])
    rep = client.call(KEY, req, GraspReply, timeout_s=30)
    assert isinstance(rep, GraspReply) and rep.request_id == req.request_id
    assert rep.ok and rep.grasps and rep.target_id == "t"
    if isinstance(client, MemoryBus):  # delivery is synchronous here
        assert {s.key.rsplit("/", 1)[-1] for s in taps} >= {"request", "reply"}


def test_bad_input_is_answered_and_the_service_keeps_serving(grasp_bus):
    client, _ = grasp_bus
    good = request("t", [TARGET])
    rep = client.call(KEY, good.model_copy(update={"target_id": "ghost"}), GraspReply, timeout_s=30)
    assert not rep.ok and "unknown target id 'ghost'" in rep.reason
    empty = good.model_copy(update={"cloud": good.cloud[:0]})
    rep = client.call(KEY, empty, GraspReply, timeout_s=30)
    assert not rep.ok and "empty" in rep.reason
    raw = json.loads(good.model_dump_json())
    raw["objects"][0]["T_base_object"]["position_m"][0] = float("nan")
    ok, payload = client.call_raw(KEY, json.dumps(raw).encode(), timeout_s=30)  # NaN: a contract violation
    assert not ok and "position_m" in payload.decode()
    ok, payload = client.call_raw(KEY, b"{not json", timeout_s=30)
    assert not ok and "not valid JSON" in payload.decode()
    assert client.call(KEY, good, GraspReply, timeout_s=30).ok  # still serving


def test_python_m_services_grasp_serves_and_stops_cleanly(router, namespace, make_bus, service_env):
    import signal

    from conftest import run_module

    proc = run_module("services.grasp", "--router", router, "--namespace", namespace, env=service_env)
    try:
        client = make_bus("cell")
        client.wait_alive(["grasp"], timeout_s=60)
        rep = client.call(KEY, request("t", [TARGET]), GraspReply, timeout_s=60)
        assert rep.ok and rep.grasps
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
