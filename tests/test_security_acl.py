"""Only the cell moves the arm: against a stack from `binpick up` (its own namespace), a raw Zenoh session
with no credentials, a wrong password, the read-only identity, the operator's or another service's cannot move
the arm, reset the sim, clear a stop, answer for a service, read configs, or write anything the recorder
stores; with the cell's credentials everything works. Every denial is shown through the real bus."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest

from common.bus import Bus, RawSession
from common.bus_config import BusConfig
from common.errors import BusError
from common.messages.sim import (
    ClearStopRequest,
    ExecuteReply,
    ExecuteRequest,
    ResetRequest,
    ScanReply,
    ScanRequest,
)
from common.recording import iter_messages
from common.robot import Q_WAIT
from common.security import Credentials
from common.supervisor import Supervisor
from conftest import REPO, free_port, wait_until

MARK = "FORGED-" + uuid.uuid4().hex[:8]  # in every payload an intruder writes; must never reach the MCAP


def _binpick(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """A stack from `binpick up` in a namespace; yields (endpoint, namespace, credentials, run dir, recordings);
    `binpick down` at the end."""
    tmp = tmp_path_factory.mktemp("acl")
    port, ns = free_port(), "acl" + uuid.uuid4().hex[:6]
    common = ["--run-dir", str(tmp / "run"), "--port", str(port), "--namespace", ns]
    up = _binpick("up", *common, "--recordings", str(tmp / "rec"), "--session", "acl")
    assert up.returncode == 0, up.stderr
    info = {"endpoint": f"tcp/127.0.0.1:{port}", "ns": ns, "cred": Credentials(tmp / "run" / "security"),
            "run": tmp / "run", "rec": tmp / "rec", "common": common, "down": None}
    yield info
    if info["down"] is None:
        _binpick("down", *common)


def _raw(stack, identity: str | None, password: str | None = None) -> RawSession:
    if identity is None:
        return RawSession(stack["endpoint"], stack["ns"])
    pw = password if password is not None else stack["cred"].identity(identity).password
    return RawSession(stack["endpoint"], stack["ns"], identity, pw)


def _bus(stack, identity: str) -> Bus:
    return Bus(BusConfig.client(stack["endpoint"], namespace=stack["ns"], security_dir=stack["cred"].root,
                                identity=identity), identity)


def _move() -> bytes:
    """A valid trajectory from the waiting posture 0.3 rad round the base: if it ran, the arm would be off."""
    q = np.vstack([Q_WAIT, Q_WAIT + np.array([0.3, 0, 0, 0, 0, 0])]).astype(np.float32)
    return ExecuteRequest(times_s=(0.0, 3.0), q_rad=q, settle_s=0.0).model_dump_json().encode()


def _hold_at_wait() -> ExecuteRequest:
    return ExecuteRequest(times_s=(0.0, 0.2), q_rad=np.vstack([Q_WAIT, Q_WAIT]).astype(np.float32), settle_s=0.0)


@pytest.mark.slow
def test_no_credentials_or_a_wrong_password_cannot_even_connect(stack):
    with pytest.raises(BusError, match="cannot open"):
        _raw(stack, None)
    with pytest.raises(BusError, match="cannot open"):
        _raw(stack, "cell", password="not-the-password")
    with pytest.raises(BusError, match="cannot open"):
        _raw(stack, "mallory", password="guess")


@pytest.mark.slow
@pytest.mark.parametrize("who", ["readonly", "operator", "grasp", "recorder"])
def test_only_the_cell_moves_the_arm_resets_or_clears_a_stop(stack, who):
    with _raw(stack, who) as s:
        assert s.get("sim/execute", _move(), timeout_s=3) == []
        assert s.get("sim/reset", ResetRequest().model_dump_json().encode(), timeout_s=3) == []
        assert s.get("sim/clear_stop", ClearStopRequest(reason=MARK).model_dump_json().encode(), 3) == []
        assert s.get("sim/scan", ScanRequest().model_dump_json().encode(), timeout_s=3) == []
        assert sorted(s.alive()) == ["cell", "grasp", "path", "recognition", "recorder", "router", "sim"]
    with _bus(stack, "cell") as cell:  # the arm is where it was: a hold at the waiting posture starts there
        rep = cell.call("sim/execute", _hold_at_wait(), ExecuteReply, 60)
        assert rep.ok and rep.completed, rep.reason


@pytest.mark.slow
@pytest.mark.parametrize("who", ["readonly", "grasp"])
def test_nobody_else_answers_for_a_service(stack, who):
    forged = ExecuteReply(ok=True, completed=True, reason=MARK).model_dump_json().encode()
    with _raw(stack, who) as s, _bus(stack, "cell") as cell:
        s.serve("sim/execute", forged)
        s.serve("recognition/recognize", forged)
        time.sleep(0.5)  # no barrier can show a declaration that the router drops: give it time to (not) spread
        for _ in range(20):
            rep = cell.call("sim/execute", _hold_at_wait(), ExecuteReply, 60)
            assert rep.reason != MARK and rep.ok and rep.completed and rep.duration_s > 0
        with _raw(stack, "cell") as raw_cell:  # every reply, not only the best match, is the sim's
            replies = raw_cell.get("sim/execute", _hold_at_wait().model_dump_json().encode(), timeout_s=30)
            assert len(replies) == 1 and MARK.encode() not in replies[0][1]


@pytest.mark.slow
def test_the_cell_works_as_today(stack):
    with _bus(stack, "cell") as cell:
        scan = cell.call("sim/scan", ScanRequest(viewpoints=("up",)), ScanReply, 60)
        assert scan.ok and len(scan.points) > 1000


@pytest.mark.slow
def test_configs_and_argv_are_the_recorders_only(stack):
    seen: list[str] = []
    with _raw(stack, "readonly") as ro, _raw(stack, "operator") as op:
        assert ro.get("sim/config", b"{}", 3) == [] and op.get("grasp/config", b"{}", 3) == []
        for s in (ro, op):
            s.subscribe("config/**", lambda k, _p: seen.append(k))
            s.subscribe("tap/*/config/**", lambda k, _p: seen.append(k))
        streams: list[str] = []
        ro.subscribe("tap/**", lambda k, _p: streams.append(k))
        time.sleep(0.5)
        sup = Supervisor(stack["run"])
        sup.restart("grasp")  # publishes config/grasp; the recorder asks grasp/config again
        with _bus(stack, "readonly") as watch:
            watch.wait_alive(["grasp"], 60)
        with _bus(stack, "cell") as cell:
            cell.call("sim/scan", ScanRequest(viewpoints=("up",)), ScanReply, 60)
        assert wait_until(lambda: any("tap/sim/scan" in k for k in streams), 10)  # a reader sees the streams
        time.sleep(1.0)
    assert seen == []


@pytest.mark.slow
def test_intruders_write_nothing_the_recorder_stores(stack):
    keys = ["sim/joint_state", "sim/truth", "cell/event", "log/sim", "config/sim", "tap/sim/execute/reply",
            "tap/cell/run/request", "recorder/status", "alive/sim", "burst/x"]
    for who in ("readonly", "operator", "grasp"):
        with _raw(stack, who) as s:
            for k in keys:
                s.put(k, json.dumps({"message": MARK, "who": who}).encode(), schema="binpick.LogRecord")
            s.token("alive/sim")  # a second token of a service that is alive
            s.token(f"alive/{who}x")
            time.sleep(0.3)
    with _bus(stack, "readonly") as watch:
        assert not {"readonlyx", "operatorx", "graspx"} & set(watch.alive())
    down = _binpick("down", *stack["common"])
    stack["down"] = down
    assert down.returncode == 0, down.stderr
    files = list(stack["rec"].glob("*_acl.mcap"))
    assert len(files) == 1
    n = 0
    for m in iter_messages(files[0]):
        n += 1
        assert MARK.encode() not in m.data, (m.topic, m.data[:200])
        assert not m.topic.endswith("x") or "alive/" not in m.topic
    assert n > 100  # the record is there: what the services wrote
