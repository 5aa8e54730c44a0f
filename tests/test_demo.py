"""End to end: `binpick demo` clears the paper's scene through every real process; the recording, its Rerun
view and replaying each planning service on it (the replies reproduced exactly)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import pytest

from common.recording import iter_messages, read_summary
from common.view import rrd_entities
from conftest import REPO, free_port


def _binpick(*args: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("demo")
    t0 = time.monotonic()
    out = _binpick("demo", "--run-dir", str(tmp / "run"), "--port", str(free_port()), "--namespace", "demotest",
                   "--recordings", str(tmp / "rec"), timeout=300)
    wall = time.monotonic() - t0
    mcaps = list((tmp / "rec").glob("*_demo.mcap"))
    return out, wall, mcaps, tmp


@pytest.mark.slow
def test_demo_clears_the_paper_scene_without_touching_non_targets(demo):
    out, wall, mcaps, _ = demo
    assert out.returncode == 0, out.stdout + out.stderr
    assert "picked 3 of 3 objects" in out.stdout, out.stdout
    assert "contacts with non-targets: 0" in out.stdout
    assert "recognition finds nothing" in out.stdout
    assert wall < 120, f"demo took {wall:.0f} s"
    assert len(mcaps) == 1


@pytest.mark.slow
def test_the_demos_stop_loses_nothing(demo):
    """Every service says at its stop how many samples it put on each key; the recording holds exactly that
    many (from start-up to the stop: 0 lost), and each service's liveliness ending."""
    _, _, mcaps, _ = demo
    s = read_summary(mcaps[0])
    services = ("sim", "recognition", "grasp", "path", "cell")
    stopped = {m.json()["service"]: m.json() for m in iter_messages(mcaps[0], topics=[
        f"binpick/config/{n}" for n in services]) if m.schema_name == "binpick.ServiceStopped"}
    assert set(stopped) == set(services)
    published = recorded = 0
    for name, msg in stopped.items():
        for key, n in msg["published"].items():
            extra = 1 if key == f"binpick/config/{name}" else 0  # the ServiceStopped itself
            got = s.counts.get(key, 0) - extra
            assert got == n, f"{name} published {n} on {key}, the recording holds {got}"
            published, recorded = published + n, recorded + got
    assert published > 1000 and recorded == published
    ends = {m.json()["service"] for m in iter_messages(mcaps[0]) if m.topic.startswith("binpick/alive/")
            and m.json().get("alive") is False}
    assert set(services) <= ends, ends
    assert s.metadata["recorder_stats"]["dropped"] == "0"


@pytest.mark.slow
def test_demo_recording_holds_every_exchange(demo):
    _, _, mcaps, _ = demo
    s = read_summary(mcaps[0])
    for key in ("sim/reset", "sim/scan", "sim/execute", "recognition/recognize", "grasp/plan", "path/plan",
                "cell/run"):
        assert s.counts.get(f"binpick/tap/{key}/request", 0) >= 1, key
        assert s.counts.get(f"binpick/tap/{key}/reply", 0) >= 1, key
    assert s.counts["binpick/cell/event"] > 10 and s.counts["binpick/sim/joint_state"] > 100
    assert {"session", "config/cell", "config/recognition"} <= set(s.metadata)
    run = [json.loads(m.data) for m in iter_messages(mcaps[0], topics=["binpick/tap/cell/run/reply"])]
    assert run[0]["picked"] == 3 and [p["result"] for p in run[0]["picks"]].count("picked") == 3


@pytest.mark.slow
def test_demo_rrd_holds_the_expected_entities(demo):
    _, _, mcaps, _ = demo
    rrd = mcaps[0].with_suffix(".rrd")
    assert rrd.exists()
    ents = rrd_entities(rrd)
    expected = {"/world/scan/front", "/world/scan/up", "/world/scan/left", "/world/scan/right", "/world/merged",
                "/world/fitted/obj0", "/world/path/tcp", "/world/robot/wrist_3_link", "/world/truth/cyl_top",
                "/timings/phase/recognize", "/logs/cell", "/status/alive/recognition"}
    assert expected <= ents, expected - ents
    assert any(re.match(r"/world/grasp/", e) for e in ents), "no grasp candidates drawn"


@pytest.fixture(scope="module")
def live_stack(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    common = ["--run-dir", str(tmp / "run"), "--port", str(free_port()), "--namespace", "drive"]
    up = _binpick("up", *common, "--recordings", str(tmp / "rec"), timeout=180)
    try:
        assert up.returncode == 0, up.stderr
        yield common
    finally:
        _binpick("down", *common, timeout=120)


@pytest.mark.slow
@pytest.mark.parametrize("service", ["recognition", "grasp", "path"])
def test_replay_drive_reproduces_recorded_replies(demo, live_stack, service):
    _, _, mcaps, _ = demo
    out = _binpick("replay", str(mcaps[0]), "--drive", service, "--json", *live_stack, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    res = json.loads(out.stdout)
    assert res["requests"] >= 3 and res["identical"] == res["requests"]
