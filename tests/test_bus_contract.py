"""The bus contract, on the in-memory bus and over real Zenoh (router on loopback, unique namespace)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from common.bus_memory import MemoryBus
from common.errors import CallTimeout, RemoteError
from common.messages.base import Float32Array, Message, Reply, Request
from common.rpc import decode_reply
from conftest import wait_until


class EchoRequest(Request):
    text: str
    count: int = 1


class EchoReply(Reply):
    text: str


class CloudMsg(Message):
    points: Float32Array(3)


def echo(req: EchoRequest) -> EchoReply:
    if req.text == "crash":
        raise RuntimeError("boom on purpose")
    if req.text == "expected-failure":
        return EchoReply(ok=False, reason="nothing to echo", text="")
    return EchoReply(text=req.text * req.count)


@pytest.fixture(params=["memory", "zenoh"])
def pair(request):
    """(server bus, client bus, raw-call function) for both transports."""
    if request.param == "memory":
        hub: dict = {}
        srv, cli = MemoryBus(hub, "srv", max_payload_bytes=4096), MemoryBus(hub, "cli")
    else:
        make = request.getfixturevalue("make_bus")
        srv, cli = make("srv", max_payload_bytes=4096), make("cli")

    def raw(key, payload):
        return decode_reply(key, *cli.call_raw(key, payload, 5), EchoReply)

    yield srv, cli, raw


def _serve_echo(srv, cli):
    srv.serve("echo/say", EchoRequest, echo)
    srv.announce("echo")
    cli.wait_alive(["echo"], timeout_s=10)


def test_valid_request_gets_typed_reply_with_same_request_id(pair):
    srv, cli, _ = pair
    _serve_echo(srv, cli)
    req = EchoRequest(text="ab", count=2)
    rep = cli.call("echo/say", req, EchoReply, timeout_s=5)
    assert isinstance(rep, EchoReply) and rep.text == "abab" and rep.ok
    assert rep.request_id == req.request_id


def test_expected_failure_is_a_value(pair):
    srv, cli, _ = pair
    _serve_echo(srv, cli)
    rep = cli.call("echo/say", EchoRequest(text="expected-failure"), EchoReply, timeout_s=5)
    assert rep.ok is False and rep.reason == "nothing to echo"


@pytest.mark.parametrize("payload, kind, words", [
    (b"{not json", "malformed", "not valid JSON"),
    (b'{"text": 5}', "invalid", "text"),
    (b'{"text": "x", "bogus": 1}', "invalid", "bogus"),
    (b'{"text": "' + b"x" * 5000 + b'"}', "oversized", "exceeds the limit of 4096 bytes"),
    (b'{"text": "crash"}', "handler", "boom on purpose"),
])
def test_bad_payloads_get_error_replies_and_service_keeps_serving(pair, payload, kind, words):
    srv, cli, raw = pair
    _serve_echo(srv, cli)
    with pytest.raises(RemoteError) as info:
        raw("echo/say", payload)
    assert info.value.kind == kind
    assert words in str(info.value)
    assert cli.call("echo/say", EchoRequest(text="still here"), EchoReply, 5).text == "still here"


def test_taps_copy_requests_replies_and_errors(pair):
    srv, cli, raw = pair
    seen: list[tuple[str, str]] = []
    lock = threading.Lock()

    def on(sample):
        with lock:
            seen.append((sample.key, sample.schema))

    cli.subscribe_raw("binpick/tap/**", on)
    _serve_echo(srv, cli)
    req = EchoRequest(text="t")
    cli.call("echo/say", req, EchoReply, 5)
    with pytest.raises(RemoteError):
        raw("echo/say", b"{")
    expected = {("binpick/tap/echo/say/request", "binpick.EchoRequest"),
                ("binpick/tap/echo/say/reply", "binpick.EchoReply"),
                ("binpick/tap/echo/say/error", "binpick.ErrorReply")}
    assert wait_until(lambda: expected <= set(seen), 5), seen


def test_publish_subscribe_typed_cloud(pair):
    srv, cli, _ = pair
    got: list[CloudMsg] = []
    cli.subscribe("stream/cloud", CloudMsg, got.append)
    pts = np.random.default_rng(0).normal(size=(9000, 3)).astype(np.float32)
    if isinstance(srv, MemoryBus):
        srv.publish("stream/cloud", CloudMsg(points=pts))
    else:
        # a subscription needs a moment to propagate through the router: publish until one arrives
        assert wait_until(lambda: (srv.publish("stream/cloud", CloudMsg(points=pts)) or bool(got)), 5, 0.05)
    assert wait_until(lambda: bool(got), 5)
    np.testing.assert_array_equal(got[0].points, pts)


def test_call_timeout_names_key_and_alive_services(pair):
    srv, cli, _ = pair
    _serve_echo(srv, cli)
    with pytest.raises(CallTimeout) as info:
        cli.call("nobody/home", EchoRequest(text="x"), EchoReply, timeout_s=0.3)
    assert "binpick/nobody/home" in str(info.value) and "echo" in str(info.value)


def test_liveliness_appears_and_vanishes(pair):
    srv, cli, _ = pair
    events: list[tuple[str, bool]] = []
    cli.on_liveliness(lambda s, a: events.append((s, a)))
    srv.announce("thing")
    assert wait_until(lambda: ("thing", True) in events, 5)
    assert "thing" in cli.wait_alive(["thing"], timeout_s=5)
    srv.close()
    assert wait_until(lambda: ("thing", False) in events, 5)
