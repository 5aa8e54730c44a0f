"""The recorder under a burst over the real bus, a SIGKILL with recovery, the writer in memory, and the Foxglove
channels it writes beside the bus traffic."""

from __future__ import annotations

import io
import json
import os
import signal
import time

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from common.bus_memory import MemoryBus
from common.foxglove.robot import viewer_urdf
from common.messages import register_message
from common.messages.base import Float32Array, Message
from common.messages.infra import LogRecord, RecorderStatus, StatusRequest
from common.messages.sim import JointState
from common.recording import iter_messages, read_summary
from conftest import run_module, wait_until
from foxglove_checks import foxglove_channels, robot_description
from services.recorder.config import RecorderConfig
from services.recorder.service import register
from services.recorder.writer import McapSessionWriter


@register_message
class BurstCloud(Message):
    points: Float32Array(3)


def _log(i: int) -> LogRecord:
    return LogRecord(service="burst", level="INFO", logger="t", message=f"m{i}", pid=1)


def test_writer_round_trip_in_memory():
    buf = io.BytesIO()
    w = McapSessionWriter(buf, metadata={"session": {"k": "v"}})
    for i in range(100):
        w.put("binpick/log/x", "binpick.LogRecord", _log(i).model_dump_json().encode())
    w.put("binpick/other", "not.ours", b'{"a": 1}')
    st = w.close()
    assert st.written == 101 and st.dropped == 0
    buf.seek(0)
    reader = make_reader(buf)
    msgs = list(reader.iter_messages())
    assert len(msgs) == 101
    schema, channel, _ = msgs[0]
    assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
    assert json.loads(schema.data)["title"] == "LogRecord"
    assert {m.name for m in reader.iter_metadata()} >= {"session", "recorder_stats"}


def _wait_recording(bus, cli, n_expected, timeout_s):
    def written():
        return cli.call("recorder/status", StatusRequest(), RecorderStatus, 5).written

    return wait_until(lambda: written() >= n_expected, timeout_s, 0.1)


def test_burst_is_recorded_whole_and_valid(make_bus, tmp_path, router):
    rec_bus = make_bus("recorder")
    finish = register(rec_bus, RecorderConfig(output_dir=tmp_path, session="burst"))
    rec_bus.announce("recorder")
    pub = make_bus("pub")
    pub.wait_alive(["recorder"], 10)
    # barrier: the recorder's subscription has reached the router once a probe is written
    assert wait_until(lambda: (pub.publish("probe", _log(-1)) or True) and
                      pub.call("recorder/status", StatusRequest(), RecorderStatus, 5).written > 0, 10, 0.05)
    base = pub.call("recorder/status", StatusRequest(), RecorderStatus, 5).written
    rng = np.random.default_rng(1)
    clouds = [rng.normal(size=(9000, 3)).astype(np.float32) for _ in range(50)]
    for i in range(10_000):
        pub.publish("burst/log", _log(i))
        if i % 200 == 0:
            pub.publish("burst/cloud", BurstCloud(points=clouds[i // 200]))
    # the status calls themselves are recorded too (request + reply taps); each log record also as a foxglove.Log
    assert _wait_recording(rec_bus, pub, base + 10_050 + 10_000, 60)
    status = pub.call("recorder/status", StatusRequest(), RecorderStatus, 5)
    assert status.dropped == 0
    finish()
    path = status.path
    summary = read_summary(path)
    assert summary.complete
    assert summary.counts["binpick/burst/log"] == 10_000
    assert summary.counts["binpick/burst/cloud"] == 50
    alive = sum(n for t, n in summary.counts.items() if t.startswith("binpick/alive/"))
    assert summary.counts["/log"] == 10_000 + summary.counts["binpick/probe"] + alive
    validators = {}
    n_logs, n_clouds = 0, 0
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(topics=["binpick/burst/log",
                                                                          "binpick/burst/cloud"]):
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            doc = json.loads(msg.data)
            validators[schema.id].validate(doc)
            if channel.topic.endswith("cloud"):
                got = BurstCloud.model_validate_json(msg.data).points
                np.testing.assert_array_equal(got, clouds[n_clouds])
                n_clouds += 1
            else:
                assert doc["message"] == f"m{n_logs}"
                n_logs += 1
    assert (n_logs, n_clouds) == (10_000, 50)


def test_sigkill_loses_at_most_the_last_seconds(make_bus, service_env, tmp_path):
    cfg = tmp_path / "recorder.json"
    cfg.write_text(json.dumps({"output_dir": str(tmp_path), "session": "killed", "flush_s": 0.5}))
    proc = run_module("services.recorder", "--config", str(cfg),
                      env=service_env)
    try:
        pub = make_bus("pub")
        pub.wait_alive(["recorder"], 20)
        assert wait_until(lambda: (pub.publish("probe", _log(-1)) or True) and
                          pub.call("recorder/status", StatusRequest(), RecorderStatus, 5).written > 0, 10, 0.05)
        for i in range(2000):
            pub.publish("crash/log", _log(i))
        assert wait_until(lambda: pub.call("recorder/status", StatusRequest(), RecorderStatus, 5).written
                          >= 2000, 20, 0.05)
        time.sleep(2.0)  # older than two flush periods: must survive the kill
        for i in range(2000, 2100):
            pub.publish("crash/late", _log(i))  # these may be lost
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    files = list(tmp_path.glob("*_killed.mcap"))
    assert len(files) == 1
    summary = read_summary(files[0], recover=True)
    assert not summary.complete
    assert summary.counts.get("binpick/crash/log") == 2000
    msgs = [m for m in iter_messages(files[0], topics=["binpick/crash/log"])]
    assert [json.loads(m.data)["message"] for m in msgs] == [f"m{i}" for i in range(2000)]


@pytest.mark.parametrize("foxglove", [True, False])
def test_foxglove_channels_and_the_urdf_beside_the_bus_traffic(tmp_path, foxglove):
    """The recorder maps what it records into Foxglove channels (decodable with the stored schemas) and writes
    the URDF as a channel and an attachment; ``foxglove=false`` leaves only the bus traffic."""
    path = tmp_path / "s.mcap"
    with MemoryBus() as bus:
        finish = register(bus, RecorderConfig(path=path, foxglove=foxglove))
        bus.announce("sim")
        for i in range(5):
            bus.publish("sim/joint_state", JointState(t_sim_s=0.01 * i, q_rad=(0.1 * i,) * 6, qd_rad_s=(0.0,) * 6,
                                                      gripper_opening_m=0.08))
        bus.publish("log/sim", LogRecord(service="sim", level="WARNING", logger="sim.core", message="slow", pid=1))
        finish()
    s = read_summary(path)
    assert s.counts["binpick/sim/joint_state"] == 5 and s.counts["binpick/log/sim"] == 1
    if not foxglove:
        assert not [t for t in s.counts if not t.startswith("binpick/")] and "foxglove" not in s.metadata
        return
    fox = foxglove_channels(path)
    assert len(fox["/tf"]) == 5 and len(fox["/tf"][0].transforms) == 9
    assert [(x.name, x.level, x.message) for x in fox["/log"] if x.file == "sim.core"] == [("sim", 3, "slow")]
    assert any(x.message == "sim appeared" for x in fox["/log"])  # liveliness, as the recorder saw it
    urdf, attached = robot_description(path)
    assert urdf == attached == viewer_urdf()
    # the URDF, 5 /tf, the log record, the liveliness change
    assert s.metadata["foxglove"] == {"written": str(1 + 5 + 1 + 1), "dropped": "0", "unmapped": "0"}
