"""A fleet on one bus, started by `binpick up --cells 2 --workers 2` (every process under supervisord): both cells
clear their piles at the same time with the shared workers, neither cell's identity reaches the other's arm, and
one MCAP records both cells under their names. Small piles (3 objects), bounded waits."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import uuid

import numpy as np
import pytest

from common.bus import Bus, RawSession
from common.bus_config import BusConfig
from common.errors import CallTimeout
from common.messages.cell import RunReply, RunRequest
from common.messages.sim import ClearStopReply, ClearStopRequest, ExecuteReply, ExecuteRequest
from common.recording import iter_messages
from common.robot import Q_WAIT
from common.security import Credentials
from conftest import REPO, free_port
from sim.scene import random_pile_scene

CELLS = ("cell0", "cell1")


def _binpick(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fleet")
    port, ns = free_port(), "fleet" + uuid.uuid4().hex[:6]
    common = ["--run-dir", str(tmp / "run"), "--port", str(port), "--namespace", ns]
    up = _binpick("up", *common, "--cells", "2", "--workers", "2", "--recordings", str(tmp / "rec"),
                  "--session", "fleet")
    assert up.returncode == 0, up.stderr
    info = {"endpoint": f"tcp/127.0.0.1:{port}", "ns": ns, "cred": Credentials(tmp / "run" / "security"),
            "rec": tmp / "rec", "common": common, "up": up.stdout, "down": None}
    yield info
    if info["down"] is None:
        _binpick("down", *common)


def _bus(fleet, identity: str) -> Bus:
    return Bus(BusConfig.client(fleet["endpoint"], namespace=fleet["ns"], security_dir=fleet["cred"].root,
                                identity=identity), identity)


@pytest.mark.slow
def test_up_starts_every_cell_and_worker_and_status_shows_them(fleet):
    programs = {"router", "recorder", *(f"{k}_w{i}" for k in ("recognition", "grasp", "path") for i in (0, 1)),
                *(f"{c}_{s}" for c in CELLS for s in ("sim", "cell"))}
    st = _binpick("status", *fleet["common"], timeout=60)
    assert st.returncode == 0, st.stderr
    rows = {line.split()[0]: line.split() for line in st.stdout.splitlines()[1:]}
    assert set(rows) == programs
    assert all(r[1] == "RUNNING" and r[-1] == "yes" for r in rows.values()), st.stdout
    js = json.loads(_binpick("status", "--json", *fleet["common"], timeout=60).stdout)
    assert (js["cells"], js["workers"]) == (2, 2) and all(s["alive"] for s in js["services"])
    assert {s["name"]: s["liveliness"] for s in js["services"]}["cell1_sim"] == "cell1/sim"


@pytest.mark.slow
def test_two_cells_with_shared_workers_both_clear_their_piles(fleet):
    replies: dict[str, RunReply] = {}
    with _bus(fleet, "operator") as op:
        def run(i: int, cell: str) -> None:
            replies[cell] = op.call(f"{cell}/cell/run", RunRequest(scene=random_pile_scene(3, 10 + i),
                                                                   session=cell), RunReply, timeout_s=600)

        threads = [threading.Thread(target=run, args=(i, c)) for i, c in enumerate(CELLS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(660)
    assert set(replies) == set(CELLS)
    for cell, r in replies.items():
        assert r.ok and r.objects_in_scene == 3 and r.picked == 3 and r.remaining_detected == 0, (cell, r.stop_reason)


def _move() -> ExecuteRequest:
    """0.3 rad round the base from the waiting posture: if it ran, that arm would be off."""
    q = np.vstack([Q_WAIT, Q_WAIT + np.array([0.3, 0, 0, 0, 0, 0])]).astype(np.float32)
    return ExecuteRequest(times_s=(0.0, 3.0), q_rad=q, settle_s=0.0)


@pytest.mark.slow
def test_a_cell_cannot_move_another_cells_arm(fleet):
    with _bus(fleet, "cell0") as cell0, _bus(fleet, "cell1") as cell1:
        # cell1 reaches its own sim (a stop-clear that finds no stop moves nothing) ...
        assert cell1.call("cell1/sim/clear_stop", ClearStopRequest(reason="fleet test"), ClearStopReply, 30).ok
        # ... cell0 reaches none of cell1's keys: the router drops the query, nothing answers
        for key, req, rep in (("cell1/sim/execute", _move(), ExecuteReply),
                              ("cell1/sim/clear_stop", ClearStopRequest(reason="fleet test"), ClearStopReply),
                              ("cell1/cell/run", RunRequest(session="intruder"), RunReply)):
            with pytest.raises(CallTimeout):
                cell0.call(key, req, rep, timeout_s=2)
    cred = fleet["cred"].identity("cell0")
    with RawSession(fleet["endpoint"], fleet["ns"], cred.user, cred.password) as raw:
        assert raw.get("cell1/sim/execute", _move().model_dump_json().encode(), timeout_s=3) == []


@pytest.mark.slow
def test_one_recording_holds_both_cells_under_their_names(fleet):
    down = _binpick("down", *fleet["common"], timeout=120)
    fleet["down"] = down
    assert down.returncode == 0, down.stderr
    (mcap,) = list(fleet["rec"].glob("*.mcap"))
    topics: dict[str, int] = {}
    served: dict[str, set[str]] = {}
    runs = {}
    for m in iter_messages(mcap):
        topics[m.topic] = topics.get(m.topic, 0) + 1
        parts = m.topic.split("/")
        if parts[1] == "tap" and parts[2] in ("recognition", "grasp", "path") and parts[-1] == "reply" \
                and parts[4] != "config":
            served.setdefault(parts[2], set()).add(parts[3])
        if m.topic.endswith("/cell/run/reply"):
            runs[parts[2]] = m.json()
    for cell in CELLS:
        for key in ("cell/event", "sim/joint_state", "tap/{c}/sim/execute/reply", "log/{c}/cell"):
            topic = "binpick/" + (key.format(c=cell) if "{c}" in key else f"{cell}/{key}")
            assert topics.get(topic, 0) > 0, topic
        assert runs[cell]["picked"] == 3
    assert set(served) == {"recognition", "grasp", "path"}  # every planner request answered by a pooled worker
    assert all(w <= {"w0", "w1"} for w in served.values())
    assert any(w == {"w0", "w1"} for w in served.values()), served  # and spread over both workers
    assert not any(t.startswith(("binpick/sim/", "binpick/cell/")) for t in topics)  # no single-cell keys
    # the Foxglove channels drawn per cell: each cell's arm and scans on its own topics, none mixed
    for cell in CELLS:
        assert topics.get(f"/{cell}/tf", 0) > 0 and topics.get(f"/{cell}/scene/fitted", 0) > 0, cell
    assert "/tf" not in topics and "/scene/fitted" not in topics
    # each cell's view: its scans and the workers' replies to its own requests, nothing of the other's
    from common.view import convert

    drawn = {c: convert(mcap, fleet["rec"] / f"{c}.rrd", cell=c).drawn for c in CELLS}
    for kind, topic in (("binpick.ScanReply", "binpick/tap/{c}/sim/scan/reply"),
                        ("binpick.RecognizeReply", None), ("binpick.GraspReply", None)):
        for c in CELLS:
            assert drawn[c][kind] > 0, (c, kind)
            if topic:
                assert drawn[c][kind] == topics[topic.format(c=c)]
    total = sum(n for t, n in topics.items() if t.startswith("binpick/tap/recognition/") and t.endswith(
        "/recognize/reply"))
    assert drawn["cell0"]["binpick.RecognizeReply"] + drawn["cell1"]["binpick.RecognizeReply"] == total
    # replay --drive recognition finds the pooled workers' calls under their kind's verb
    from common.replay import recorded_calls

    calls = recorded_calls(mcap, "recognition")
    assert len(calls) == total and {c.verb for c in calls} == {"recognize"} and all(c.reply for c in calls)
