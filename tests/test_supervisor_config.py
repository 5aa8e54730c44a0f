"""The generated supervisord config: values quoted and escaped so that paths with spaces, commas or % signs
reach the programs whole, as supervisord itself parses the file; and a stack really starting from such a
directory."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import pytest
from supervisor.options import ServerOptions

from common.bus import Bus
from common.bus_config import BusConfig
from common.supervisor import StackSpec, Supervisor, render_config
from conftest import free_port, wait_until

AWKWARD = "my runs, 5%"  # short: the supervisord socket path must fit AF_UNIX (108 bytes)


def _parsed(conf: Path) -> tuple[ServerOptions, dict]:
    opts = ServerOptions()
    opts.configfile = str(conf)
    opts.process_config(do_usage=False)
    programs = {g.name: g.process_configs[0] for g in opts.process_group_configs}
    return opts, programs


def test_supervisord_reads_back_every_path_and_value_whole(tmp_path):
    run_dir = tmp_path / AWKWARD
    rec = tmp_path / "my recordings"
    (run_dir / "logs").mkdir(parents=True)
    spec = StackSpec(run_dir=run_dir, port=7999, namespace="ns one", services=("router", "recorder"),
                     recordings=rec, session="s1")
    conf = run_dir / "supervisord.conf"
    conf.write_text(render_config(spec))
    opts, programs = _parsed(conf)
    main = opts.configroot.supervisord
    assert (main.logfile, main.pidfile) == (str(run_dir / "supervisord.log"), str(run_dir / "supervisord.pid"))
    assert main.server_configs[0]["file"] == str(run_dir / "supervisor.sock")
    router, recorder = programs["router"], programs["recorder"]
    assert shlex.split(router.command) == [sys.executable, "-m", "services.router", "--listen",
                                           "tcp/127.0.0.1:7999"]
    args = shlex.split(recorder.command)
    assert args[:3] == [sys.executable, "-m", "services.recorder"] and args[4] == str(run_dir / "recorder.json")
    assert recorder.stdout_logfile == str(run_dir / "logs" / "recorder.log")
    assert recorder.environment["BINPICK_NAMESPACE"] == "ns one"
    assert recorder.environment["BINPICK_ROUTER"] == "tcp/127.0.0.1:7999"
    assert recorder.environment["BINPICK_SECURITY_DIR"] == str((run_dir / "security").resolve())


@pytest.mark.slow
def test_a_stack_starts_and_stops_in_a_directory_with_spaces(tmp_path):
    run_dir = tmp_path / AWKWARD
    port = free_port()
    sup = Supervisor(run_dir)
    spec = StackSpec(run_dir=run_dir, port=port, namespace="spaced", services=("router", "recorder"),
                     recordings=tmp_path / "my recordings", session="spaced")
    sup.start(spec)
    try:
        with Bus(BusConfig.client(f"tcp/127.0.0.1:{port}", namespace="spaced", security_dir=spec.security_dir,
                                  identity="readonly"), "probe") as bus:
            assert "recorder" in bus.wait_alive(["router", "recorder"], timeout_s=60)
        assert wait_until(lambda: all(p.state == "RUNNING" for p in sup.processes()), 15)  # after startsecs
        assert (run_dir / "logs" / "recorder.log").exists()
    finally:
        sup.stop()
    assert wait_until(lambda: len(list((tmp_path / "my recordings").glob("*_spaced.mcap"))) == 1, 10)
