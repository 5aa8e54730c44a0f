"""Replay: the JSON diff, re-driving a service on recorded requests, republishing a recording."""

from __future__ import annotations

from common.bus_memory import MemoryBus
from common.messages import register_message
from common.messages.base import Reply, Request
from common.replay import diff_json, drive_service, recorded_calls, republish
from services.recorder.writer import McapSessionWriter


@register_message
class AddRequest(Request):
    a: int
    b: int


@register_message
class AddReply(Reply):
    total: int
    timings: dict[str, float] = {}


def test_diff_ignores_wall_clock_fields_only():
    rec = {"stamp_ns": 1, "x": [1, 2, {"e_mm": 1.5}], "timings": {"icp": 3.0}, "ok": True}
    live = {"stamp_ns": 2, "x": [1, 2, {"e_mm": 1.5}], "timings": {"icp": 9.0}, "ok": True}
    assert diff_json(rec, live) == []
    live2 = {**live, "x": [1, 3, {"e_mm": 1.6}], "ok": False}
    assert diff_json(rec, live2) == ["ok: True -> False", "x[1]: 2 -> 3", "x[2].e_mm: 1.5 -> 1.6"]
    assert diff_json({"a": [1]}, {"a": [1, 2]}) == ["a: length 1 -> 2"]


def _record(tmp_path, handler):
    hub: dict = {}
    srv, cli = MemoryBus(hub, "srv"), MemoryBus(hub, "cli")
    path = tmp_path / "s.mcap"
    w = McapSessionWriter(path)
    cli.subscribe_raw("binpick/**", lambda s: w.put(s.key, s.schema, s.payload, s.stamp_ns))
    srv.serve("adder/add", AddRequest, handler)
    for a in range(5):
        cli.call("adder/add", AddRequest(a=a, b=10), AddReply)
    ok, _ = cli.call_raw("adder/add", b"{broken", 1)
    assert not ok
    w.close()
    return path


def test_drive_reproduces_then_finds_the_changed_field(tmp_path):
    path = _record(tmp_path, lambda q: AddReply(total=q.a + q.b, timings={"add": 0.1}))
    calls = recorded_calls(path, "adder")
    assert len(calls) == 5 and all(c.reply is not None for c in calls)  # the malformed one has no request tap
    hub: dict = {}
    live, drv = MemoryBus(hub, "live"), MemoryBus(hub, "drv")
    live.serve("adder/add", AddRequest, lambda q: AddReply(total=q.a + q.b, timings={"add": 0.7}))
    results = list(drive_service(drv, path, "adder"))
    assert [r.identical for r in results] == [True] * 5
    # a regression in the live service shows up as the field that changed
    live.serve("adder/add", AddRequest, lambda q: AddReply(total=q.a + q.b + (q.a == 3)))
    results = list(drive_service(drv, path, "adder"))
    assert [r.identical for r in results] == [True, True, True, False, True]
    assert results[3].differences == ["total: 13 -> 14"]


def test_republish_filters_keys(tmp_path):
    path = _record(tmp_path, lambda q: AddReply(total=q.a + q.b))
    bus = MemoryBus()
    got = []
    bus.subscribe_raw("binpick/**", lambda s: got.append(s.key))
    n = republish(bus, path, speed=0, keys=r"/reply$")
    assert n == 5 and set(got) == {"binpick/tap/adder/add/reply"}
