"""`binpick bench bus --json` runs end to end (short) and reports every figure the issue names."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import REPO


@pytest.mark.slow
def test_bench_bus_json_short_run():
    out = subprocess.run([sys.executable, "-m", "cli.main", "bench", "bus", "--json", "--calls", "100",
                          "--cloud-calls", "20", "--duration", "2", "--rate", "2000"],
                         cwd=REPO, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    f = json.loads(out.stdout)
    assert f["rpc_small"]["n"] == 100 and f["rpc_small"]["median_ms"] > 0
    assert f["rpc_cloud_9000"]["n"] == 20
    assert f["recorder"]["dropped"] == 0 and f["recorder"]["lost"] == 0 and f["recorder"]["sent"] > 1000
