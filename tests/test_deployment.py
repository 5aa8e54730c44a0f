"""The Docker deployment on loopback: the compose file's commands and environment, each process with only its
own secrets directory (`binpick credentials deploy`), TLS to its router; two routers joined as
docker/zenoh/router-host-{a,b}.json5 join them (host names mapped to localhost, the certificate made for it).
The cell on host B runs a session against the sim on host A; the recording on host A is complete."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from common.bus import Bus
from common.bus_config import BusConfig
from common.messages.cell import RunReply, RunRequest
from common.recording import read_summary
from common.supervisor import SERVICES
from conftest import REPO, free_port

DOCKER = REPO / "docker"
HOST_A = ("router", "recorder", "sim")  # the rest on host B


def _compose() -> dict:
    return yaml.safe_load((DOCKER / "compose.yaml").read_text())


def _router_file(src: Path, dst: Path, ports: dict[str, int]) -> Path:
    """The host's router config with its host names mapped to localhost on test ports (nothing else changed)."""
    text = src.read_text()
    for host, port in ports.items():
        text = text.replace(f"tls/{host}:7447", f"tls/localhost:{port}")
    dst.write_text(text)
    return dst


def _start(cmd: list[str], env: dict, cwd: Path, log: Path) -> subprocess.Popen:
    e = {k: v for k, v in os.environ.items() if not k.startswith("BINPICK_")}
    e.update(env, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, *cmd[1:]], env=e, cwd=cwd, stdout=log.open("w"),
                            stderr=subprocess.STDOUT)


@pytest.mark.slow
def test_two_hosts_on_loopback_with_the_deployments_configuration(tmp_path):
    ports = {"cell-host-a": free_port(), "cell-host-b": free_port()}
    ns = "deploytest"
    dep = subprocess.run([sys.executable, "-m", "cli.main", "credentials", "deploy", "--run-dir",
                          str(tmp_path / "run"), "--host", "localhost", "--out", str(tmp_path / "deploy")],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert dep.returncode == 0, dep.stderr
    for name in SERVICES:  # each container's directory holds its own password only
        files = sorted(p.name for p in (tmp_path / "deploy" / name).glob("*.json"))
        assert files == (["policy.json", "router.json"] if name == "router" else [f"{name}.json"]), files
    services = _compose()["services"]
    procs: list[tuple[str, subprocess.Popen]] = []
    (tmp_path / "logs").mkdir()
    try:
        for host in ("a", "b"):
            cfg = _router_file(DOCKER / "zenoh" / f"router-host-{host}.json5", tmp_path / f"router-{host}.json5",
                               ports)
            env = {**services["router"]["environment"], "BINPICK_SECURITY_DIR": str(tmp_path / "deploy" / "router"),
                   "BINPICK_NAMESPACE": ns}
            cmd = ["python", "-m", "services.router", "--zenoh-config", str(cfg)]
            procs.append((f"router-{host}", _start(cmd, env, tmp_path, tmp_path / "logs" / f"router-{host}.log")))
        for name in SERVICES:
            if name == "router":
                continue
            svc = services[name]
            host = "cell-host-a" if name in HOST_A else "cell-host-b"
            env = {k: str(v) for k, v in svc["environment"].items()}
            assert env["BINPICK_ROUTER"] == "tls/router:7447" and env["BINPICK_IDENTITY"] == name
            env.update(BINPICK_ROUTER=f"tls/localhost:{ports[host]}", BINPICK_NAMESPACE=ns,
                       BINPICK_SECURITY_DIR=str(tmp_path / "deploy" / name))
            procs.append((name, _start(svc["command"], env, tmp_path, tmp_path / "logs" / f"{name}.log")))
        op = BusConfig.client(f"tls/localhost:{ports['cell-host-a']}", namespace=ns, allow_remote=False,
                              security_dir=tmp_path / "deploy" / "operator", identity="operator")
        with Bus(op, "operator") as bus:
            bus.wait_alive([n for n in SERVICES], timeout_s=180)
            rep = bus.call("cell/run", RunRequest(session="deploy", max_cycles=1), RunReply, timeout_s=600)
            assert rep.ok and rep.picks and rep.picks[0].result == "picked", rep.reason
    finally:
        order = [p for n, p in procs if not n.startswith("router") and n != "recorder"]
        order += [p for n, p in procs if n == "recorder"] + [p for n, p in procs if n.startswith("router")]
        for group in (order[:-3], order[-3:-2], order[-2:]):
            for p in group:
                p.send_signal(signal.SIGTERM)
            for p in group:
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
    files = list((tmp_path / "recordings").glob("*.mcap"))
    assert len(files) == 1, [p.read_text()[-500:] for p in (tmp_path / "logs").glob("*.log")]
    s = read_summary(files[0])
    assert s.complete and s.counts.get("binpick/tap/sim/execute/reply", 0) >= 1
    assert s.counts.get("binpick/tap/cell/run/reply") == 1


def test_the_compose_file_gives_each_service_its_identity_tls_and_only_its_own_secrets():
    services = _compose()["services"]
    assert services["router"]["command"][-2:] == ["--listen", "tls/router:7447"]
    for name, svc in services.items():
        env = svc["environment"]
        assert env["BINPICK_SECURITY_DIR"] == "/run/binpick/security" and env["BINPICK_ALLOW_REMOTE"] == "1"
        mounts = [v for v in svc["volumes"] if v.endswith(":/run/binpick/security:ro")]
        assert mounts == [f"../.binpick/deploy/{name}:/run/binpick/security:ro"], (name, svc["volumes"])
        if name != "router":
            assert env["BINPICK_IDENTITY"] == name and env["BINPICK_ROUTER"] == "tls/router:7447"
    text = (DOCKER / "compose.yaml").read_text()
    assert not re.search(r"(?i)password\s*:", text)  # no secret in the file
    for host in ("a", "b"):
        doc = (DOCKER / "zenoh" / f"router-host-{host}.json5").read_text()
        assert re.findall(r'"(\w+)/cell-host', doc) and set(re.findall(r'"(\w+)/cell-host', doc)) == {"tls"}
    assert json.loads(json.dumps(services["recorder"]["environment"]))["BINPICK_AWAIT_RECORDER_S"] == "0"
