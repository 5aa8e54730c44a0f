"""Live views' parts without a stack: the feed (bus samples and liveliness to one sink thread, drops counted),
the Foxglove WebSocket server (a client gets the Foxglove and binpick channels, and each channel's last message
when it subscribes late), and the loopback rule for a Rerun viewer's address."""

from __future__ import annotations

import json
import threading
import time

import pytest

from cli.view import check_loopback_url
from common.bus_memory import MemoryBus
from common.errors import ConfigError
from common.foxglove.server import FoxgloveLive
from common.live import LiveFeed
from common.messages import wire_name
from common.messages.infra import LogRecord
from common.messages.sim import JointState
from conftest import free_port, wait_until
from live_clients import FoxgloveClient


def _js(i: int) -> JointState:
    return JointState(t_sim_s=0.01 * i, q_rad=(0.01 * i,) * 6, qd_rad_s=(0.0,) * 6, gripper_opening_m=0.08)


def test_feed_delivers_samples_and_liveliness_in_order():
    got = []
    with MemoryBus() as bus:
        feed = LiveFeed(bus, lambda *s: got.append(s))
        bus.announce("sim")
        for i in range(20):
            bus.publish("sim/joint_state", _js(i))
        st = feed.close()
    assert st.received == st.delivered == 21 and st.dropped == st.failed == 0
    assert got[0][:2] == ("binpick/alive/sim", "binpick.LivelinessChange")
    assert [json.loads(g[2])["t_sim_s"] for g in got[1:]] == pytest.approx([0.01 * i for i in range(20)])


def test_a_slow_viewer_loses_samples_counted_not_the_bus():
    release = threading.Event()
    with MemoryBus() as bus:
        feed = LiveFeed(bus, lambda *s: release.wait(10), queue_size=5)
        t0 = time.monotonic()
        for i in range(50):
            bus.publish("sim/joint_state", _js(i))
        assert time.monotonic() - t0 < 2  # the publisher never waited on the viewer
        release.set()
        st = feed.close()
    assert st.received == 50 and st.dropped >= 40 and st.delivered == 50 - st.dropped


def test_foxglove_server_serves_both_kinds_of_channel_and_the_last_message_to_late_clients():
    port = free_port()
    live = FoxgloveLive(port)
    try:
        live.feed("binpick/sim/joint_state", wire_name(JointState), _js(3).model_dump_json().encode(), 5)
        live.feed("binpick/log/sim", wire_name(LogRecord), LogRecord(
            service="sim", level="INFO", logger="sim", message="ready", pid=1).model_dump_json().encode(), 6)
        client = FoxgloveClient(port, timeout_s=30)  # joins after everything was sent
        client.start()
        want = {"/robot_description", "/tf", "/log", "binpick/sim/joint_state", "binpick/log/sim"}
        assert wait_until(lambda: want <= set(client.counts), 20), dict(client.counts)
        client.stop()
    finally:
        live.stop()
    assert client.channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert client.channels["binpick/sim/joint_state"]["schemaName"] == "binpick.JointState"
    assert json.loads(client.last["binpick/sim/joint_state"])["t_sim_s"] == pytest.approx(0.03)
    assert json.loads(client.last["/robot_description"])["data"].startswith("<?xml")


@pytest.mark.parametrize("url", ["rerun+http://127.0.0.1:9876/proxy", "rerun+http://localhost:9876/proxy",
                                 "rerun+http://127.3.4.5:1/proxy", "rerun+http://[::1]:9876/proxy"])
def test_rerun_viewers_on_this_machine_are_accepted(url):
    assert check_loopback_url(url) == url


@pytest.mark.parametrize("url", ["rerun+http://10.0.0.2:9876/proxy", "rerun+http://viewer.lan:9876/proxy",
                                 "rerun+http://0.0.0.0:9876/proxy"])
def test_rerun_viewers_elsewhere_are_refused(url):
    with pytest.raises(ConfigError, match="not on this machine"):
        check_loopback_url(url)
