"""End to end: `binpick up` starts the services under supervisord, `status` (and `status --json`), `down`; the
MCAP is readable."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from common.recording import read_summary
from conftest import REPO, free_port


def _binpick(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.slow
def test_up_status_down_leaves_a_readable_recording(tmp_path):
    port = str(free_port())
    common = ["--run-dir", str(tmp_path / "run"), "--port", port, "--namespace", "stacktest"]
    up = _binpick("up", *common, "--recordings", str(tmp_path / "rec"), "--session", "stacktest")
    try:
        assert up.returncode == 0, up.stderr
        assert "router" in up.stdout and "recorder" in up.stdout
        st = _binpick("status", *common)
        assert st.returncode == 0, st.stderr
        for line in st.stdout.splitlines()[1:]:
            assert "RUNNING" in line and line.rstrip().endswith("yes"), st.stdout
        js = _binpick("status", "--json", *common)
        status = json.loads(js.stdout)
        assert js.returncode == 0 and status["running"] is True
        assert {s["name"] for s in status["services"]} == {"router", "recorder", "sim", "recognition", "grasp",
                                                           "path", "cell"}
        assert all(s["state"] == "RUNNING" and s["alive"] and s["pid"] > 0 for s in status["services"])
    finally:
        down = _binpick("down", *common)
    assert down.returncode == 0, down.stderr
    files = list((tmp_path / "rec").glob("*_stacktest.mcap"))
    assert len(files) == 1
    summary = read_summary(files[0])
    assert summary.complete
    assert "binpick/alive/router" in summary.counts
    info = _binpick("info", str(files[0]))
    assert info.returncode == 0 and "binpick/alive/router" in info.stdout
