"""End to end: `binpick demo` clears the paper's scene through every real process; the recording (its binpick
and Foxglove channels), its Rerun view, the live views that watched it (Rerun and Foxglove clients counting what
they got) and replaying each planning service on it (the replies reproduced exactly)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from common.kinematics import lrf_pose, tcp_pose
from common.messages.sim import ScanReply
from common.recording import iter_messages, read_summary
from common.view import rrd_entities
from conftest import REPO, free_port
from foxglove_checks import cloud_points, entities, foxglove_channels, frame_in_base, pose_matrix, robot_description
from live_clients import FoxgloveClient, RerunSink


def _binpick(*args: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


class DemoRun(NamedTuple):
    out: subprocess.CompletedProcess
    wall: float
    mcaps: list[Path]
    tmp: Path
    rerun: str  # what `binpick view --live` printed
    live_rrd: Path  # what the Rerun sink it streamed to saved
    foxglove: str  # what `binpick view --foxglove` printed
    ws: FoxgloveClient  # the WebSocket client that watched it


def _stop(proc: subprocess.Popen, timeout_s: float = 60.0) -> str:
    """End a live view by its PID with Ctrl-C (it flushes and says what it streamed); its output."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=10)
    return out


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """`binpick demo`, watched live while it runs: `binpick view --live` streaming to a Rerun sink and
    `binpick view --foxglove` serving a WebSocket client, both on loopback, both started before the stack."""
    tmp = tmp_path_factory.mktemp("demo")
    stack = ["--port", str(free_port()), "--namespace", "demotest"]
    sink = RerunSink(tmp / "live.rrd", free_port())
    ws_port = free_port()
    run_dir = ["--run-dir", str(tmp / "run")]  # the stack's credentials, which the views wait for
    views = [subprocess.Popen([sys.executable, "-m", "cli.main", "view", *args, *stack, *run_dir], cwd=REPO,
                              text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
             for args in (["--live", "--connect", sink.url], ["--foxglove", "--ws-port", str(ws_port)])]
    ws = FoxgloveClient(ws_port, timeout_s=300)
    ws.start()
    try:
        t0 = time.monotonic()
        out = _binpick("demo", *run_dir, *stack, "--recordings", str(tmp / "rec"),
                       timeout=300)
        wall = time.monotonic() - t0
    finally:  # every one of them ended, whatever failed
        try:
            rerun, foxglove = [_stop(v) for v in views]
        finally:
            ws.stop()
            sink.stop()
    mcaps = list((tmp / "rec").glob("*_demo.mcap"))
    return DemoRun(out, wall, mcaps, tmp, rerun, tmp / "live.rrd", foxglove, ws)


@pytest.mark.slow
def test_demo_clears_the_paper_scene_without_touching_non_targets(demo):
    out, wall, mcaps = demo.out, demo.wall, demo.mcaps
    assert out.returncode == 0, out.stdout + out.stderr
    assert "picked 3 of 3 objects" in out.stdout, out.stdout
    assert "contacts with non-targets: 0" in out.stdout
    assert "recognition finds nothing" in out.stdout
    # the summary's cycle time: robot time by phase, the scans' sweeps among it
    line = next(x for x in out.stdout.splitlines() if x.strip().startswith("by phase, medians"))
    phases = dict(kv.strip().rsplit(" ", 1) for kv in line.split(":", 1)[1].split(", "))
    assert float(phases["scan"]) > 0.3 and float(phases["close"]) >= 0.6 and float(phases["transfer"]) > 0.3
    assert "picks/h" in out.stdout
    assert wall < 120, f"demo took {wall:.0f} s"
    assert len(mcaps) == 1


@pytest.mark.slow
def test_the_demos_stop_loses_nothing(demo):
    """Every service says at its stop how many samples it put on each key; the recording holds exactly that
    many (from start-up to the stop: 0 lost), and each service's liveliness ending."""
    mcaps = demo.mcaps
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
    mcaps = demo.mcaps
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
    mcaps = demo.mcaps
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
    mcaps = demo.mcaps
    out = _binpick("replay", str(mcaps[0]), "--drive", service, "--json", *live_stack, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    res = json.loads(out.stdout)
    assert res["requests"] >= 3 and res["identical"] == res["requests"]


@pytest.mark.slow
def test_demo_mcap_holds_valid_foxglove_channels_and_the_urdf(demo):
    """Every message of every foxglove.* channel decodes with the schema stored in the file (foxglove-sdk's),
    and carries what the binpick messages beside it say: the scans, the arm's links, the cell, the fitted
    parts, the grasps, the path and the logs; the URDF (channel and attachment) names the links /tf moves."""
    import pinocchio as pin

    mcaps = demo.mcaps
    fox = foxglove_channels(mcaps[0])
    rec = {}
    for m in iter_messages(mcaps[0]):
        if m.topic.startswith("binpick/"):
            rec.setdefault(m.topic, []).append(m.json())
    # scans per view and the merged cloud: the same float32 points
    scans = rec["binpick/tap/sim/scan/reply"]
    for view in ("front", "up", "left", "right"):  # counted per view: a re-scan sweeps the up view again
        assert len(fox[f"/scan/{view}"]) == sum(view in sc["view_names"] for sc in scans) > 0
    s0 = ScanReply.model_validate(scans[0])
    k = s0.view_names.index("up")
    start = sum(s0.view_counts[:k])
    assert np.array_equal(cloud_points(fox["/scan/up"][0]), s0.points[start:start + s0.view_counts[k]])
    merged = [cloud_points(pc) for pc in fox["/recognition/merged"]]
    assert len(merged) == len(rec["binpick/tap/recognition/recognize/request"]) and len(merged[0]) > 10_000
    # the arm's links: one FrameTransforms per joint state, composing to the kinematics' TCP and LRF poses
    states = rec["binpick/sim/joint_state"]
    assert len(fox["/tf"]) == len(states)
    for tfs, js in list(zip(fox["/tf"], states, strict=True))[::50]:
        q = np.array(js["q_rad"])
        assert np.allclose(frame_in_base(tfs, "tcp"), tcp_pose(q), atol=1e-9)
        assert np.allclose(frame_in_base(tfs, "lrf"), lrf_pose(q), atol=1e-9)
    links = {t.child_frame_id for t in fox["/tf"][0].transforms} | {"base_link"}
    # the cell, the fitted parts (the catalogue's cylinder at the detection), grasps by reason, the TCP path
    assert set(entities(fox["/scene/cell"][0])) == {"table", "dropoff"}
    det = rec["binpick/tap/recognition/recognize/reply"][0]["detections"][0]
    cyl = entities(fox["/scene/fitted"][0])["obj0"].cylinders[0]
    assert (cyl.size.x, cyl.size.y, cyl.size.z) == pytest.approx((0.06, 0.06, 0.15))
    assert np.allclose(pose_matrix(cyl.pose)[:3, 3], det["T_base_object"]["position_m"], atol=1e-9)
    for upd, g in zip(fox["/scene/grasps"], rec["binpick/tap/grasp/plan/reply"], strict=True):
        ents = entities(upd)
        assert len(ents["ranked"].arrows) == len(g["grasps"]) > 0 and ents["chosen_hand"].cubes
        rejected = ents["rejected"].lines[0]
        assert len(rejected.points) == len(rejected.colors) == 2 * len(g["rejections"]["reason"])
        assert len({(c.r, c.g, c.b) for c in rejected.colors}) >= 2  # coloured by reason
    paths = [entities(u)["tcp"] for u in fox["/scene/path"]]
    assert len(paths) == len(rec["binpick/tap/path/plan/reply"]) and all(len(p.lines) >= 3 for p in paths)
    assert {e for u in fox["/scene/truth"] for e in entities(u)} == {"cyl_left", "cyl_right", "cyl_top"}
    # the true parts' shapes sent when the set changed, their frames moved by every truth message
    assert len(fox["/scene/truth"]) < len(fox["/truth/tf"]) == len(rec["binpick/sim/truth"])
    assert {t.child_frame_id for t in fox["/truth/tf"][0].transforms} == {
        "truth/cyl_left", "truth/cyl_right", "truth/cyl_top"}
    # logs: every service's log records and the cell's events, with valid levels
    logs = fox["/log"]
    assert {x.name for x in logs} >= {"sim", "recognition", "grasp", "path", "cell", "recorder"}
    assert all(1 <= x.level <= 5 and x.message for x in logs)
    assert sum(x.file == "pick_result" for x in logs) == 3
    # the URDF: on /robot_description and attached, pinocchio reads it, its links are the frames /tf moves
    urdf, attached = robot_description(mcaps[0])
    assert urdf == attached and urdf.count("<visual") >= 9
    model = pin.buildModelFromXML(urdf)
    assert model.nq == 6 and links <= {f.name for f in model.frames}


@pytest.mark.slow
def test_the_foxglove_layout_names_what_the_demo_records(demo):
    """docs/foxglove/layout.json: every panel it places is configured, and every topic its panels read is in
    the demo's recording."""
    layout = json.loads((REPO / "docs" / "foxglove" / "layout.json").read_text())

    def panels(node):
        return [node] if isinstance(node, str) else panels(node["first"]) + panels(node["second"])

    placed = panels(layout["layout"])
    assert set(placed) == set(layout["configById"]) and any(p.startswith("3D!") for p in placed)
    cfg = layout["configById"]
    wanted = set(cfg["3D!cell"]["topics"]) | {cfg["RosOut!log"]["topicToRender"]}
    wanted |= {re.match(r'"([^"]+)"', p["value"]).group(1) for p in cfg["Plot!timings"]["paths"]}
    recorded = set(read_summary(demo.mcaps[0]).counts)
    assert wanted <= recorded, wanted - recorded


def _rrd_rows(rrd: Path) -> int:
    """The rows an .rrd holds (``rerun rrd stats``, Overview)."""
    exe = Path(sys.executable).with_name("rerun")
    out = subprocess.run([str(exe), "rrd", "stats", str(rrd)], capture_output=True, text=True, timeout=120,
                         check=True).stdout
    digits = re.search(r"^num_rows = (.+)$", out, flags=re.M).group(1)
    return int(re.sub(r"\D", "", digits))  # printed with thin-space thousands separators


@pytest.mark.slow
def test_binpick_view_live_streamed_the_demo_to_a_rerun_server(demo):
    """The Rerun sink `binpick view --live` streamed to holds what the offline view draws: the scans, the merged
    cloud, the fitted parts, the path, the arm moving and the logs, as they happened."""
    assert demo.out.returncode == 0
    m = re.search(r"streamed (\d+) of (\d+) messages \((\d+) dropped, (\d+) failed\)", demo.rerun)
    assert m, demo.rerun
    delivered, received, dropped, failed = map(int, m.groups())
    assert delivered == received > 1000 and dropped == failed == 0
    ents = rrd_entities(demo.live_rrd)
    expected = {"/world/scan/front", "/world/scan/up", "/world/merged", "/world/fitted/obj0", "/world/path/tcp",
                "/world/robot/wrist_3_link", "/world/truth/cyl_top", "/timings/phase/recognize", "/logs/cell"}
    assert expected <= ents, expected - ents
    joint_states = read_summary(demo.mcaps[0]).counts["binpick/sim/joint_state"]
    assert _rrd_rows(demo.live_rrd) > joint_states  # every joint state moves seven links


@pytest.mark.slow
def test_binpick_view_foxglove_served_the_demo_to_a_websocket_client(demo):
    """A Foxglove WebSocket client of `binpick view --foxglove` got the Foxglove channels (decodable with the
    schemas the server advertised) and the binpick ones, as the recording holds them."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    ws = demo.ws
    assert ws.error is None and ws.server_info.get("name") == "binpick", (ws.error, demo.foxglove)
    assert "ws://127.0.0.1:" in demo.foxglove and "streamed" in demo.foxglove
    counts = ws.counts
    for topic in ("/scan/front", "/scan/up", "/recognition/merged", "/scene/cell", "/scene/fitted",
                  "/scene/grasps", "/scene/path", "/robot_description"):
        assert counts[topic] >= 1, (topic, dict(counts))
    assert counts["/tf"] > 100 and counts["/log"] > 10 and counts["binpick/cell/event"] > 10
    assert ws.channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    # the 3-D channels exist before a client connects, so none of its subscriptions to them was refused
    assert not [t for t, ch in ws.channels.items() if t.startswith("/") and ws.refused[ch["id"]]], ws.refused
    fds = descriptor_pb2.FileDescriptorSet.FromString(ws.schema("/tf"))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    tfs = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.FrameTransforms"))
    last = tfs.FromString(ws.last["/tf"])
    assert [t.child_frame_id for t in last.transforms][-3:] == ["flange", "tcp", "lrf"]
    assert json.loads(ws.last["/robot_description"])["data"].startswith("<?xml")
