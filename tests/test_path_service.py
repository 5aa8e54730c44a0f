"""The path service's contract, over the in-memory bus and real Zenoh: typed replies with the request id,
expected failures as ok=false with reasons, malformed and invalid payloads (a NaN joint) as error replies,
taps published, and the service serving on."""

from __future__ import annotations

import json

import pytest

from common.bus_memory import MemoryBus
from common.messages.base import Pose
from common.messages.path import PathReply, SubTarget
from common.robot import Q_UPPER
from services.path.config import PathConfig
from services.path.inputs import default_catalogue
from services.path.scenarios import paper_objects, scenario_request
from services.path.service import KEY, register


@pytest.fixture(scope="module")
def good():
    return scenario_request(paper_objects(), "cyl_top", default_catalogue(None))


@pytest.fixture(params=["memory", "zenoh"])
def path_bus(request):
    """(client bus, server bus) with the path service registered on the server."""
    if request.param == "memory":
        hub: dict = {}
        server, client = MemoryBus(hub, "path"), MemoryBus(hub, "client")
    else:
        make_bus = request.getfixturevalue("make_bus")
        server, client = make_bus("path"), make_bus("cell")
    register(server, PathConfig())
    server.announce("path")
    client.wait_alive(["path"], timeout_s=10)
    return client, server


def test_valid_request_gets_a_typed_reply_with_its_id_and_taps(path_bus, good):
    client, _ = path_bus
    taps: list = []
    client.subscribe_raw("tap/path/plan/**", taps.append)
    rep = client.call(KEY, good, PathReply, timeout_s=30)
    assert isinstance(rep, PathReply) and rep.request_id == good.request_id
    assert rep.ok and rep.segments and len(rep.times_s) == len(rep.q_rad)
    if isinstance(client, MemoryBus):  # delivery is synchronous here
        assert {s.key.rsplit("/", 1)[-1] for s in taps} >= {"request", "reply"}


def test_bad_input_is_answered_and_the_service_keeps_serving(path_bus, good):
    client, _ = path_bus
    far = good.model_copy(update={"T_base_place": Pose(position_m=(3.0, 0.0, 0.2))})
    rep = client.call(KEY, far, PathReply, timeout_s=30)
    assert not rep.ok and "unreachable" in rep.reason
    bad_sub = good.model_copy(update={"sub_targets": [SubTarget(name="s", q_rad=tuple(Q_UPPER + 1))]})
    rep = client.call(KEY, bad_sub, PathReply, timeout_s=30)
    assert not rep.ok and "outside the joint limits" in rep.reason
    raw = json.loads(good.model_dump_json())
    raw["q_current_rad"][2] = float("nan")
    ok, payload = client.call_raw(KEY, json.dumps(raw).encode(), timeout_s=30)  # NaN: a contract violation
    assert not ok and "q_current_rad" in payload.decode()
    ok, payload = client.call_raw(KEY, b"{not json", timeout_s=30)
    assert not ok
    assert client.call(KEY, good, PathReply, timeout_s=30).ok  # still serving
