"""`binpick bench fleet` end to end (two stacks under supervisord, one-object piles): the fleet's picks per hour
printed beside one cell's, each cell's, and the workers' share."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import REPO


@pytest.mark.slow
def test_the_bench_prints_the_fleets_picks_per_hour_beside_one_cells():
    p = subprocess.run([sys.executable, "-m", "cli.main", "bench", "fleet", "--cells", "2", "--workers", "1",
                        "--objects", "1", "--seed", "3"], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    rows = {line.split()[0]: line.split() for line in p.stdout.splitlines()[2:] if line.startswith("  ")}
    for name in ("one", "cell0", "cell1", "fleet"):
        assert name in rows, p.stdout
    assert rows["one"][3] == "2/2" and rows["fleet"][2] == "2/2", p.stdout  # both piles cleared both ways
    assert float(rows["one"][2]) > 0 and float(rows["fleet"][1]) > 0
    assert re.search(r"x\d+\.\d\d one cell's picks per hour", p.stdout)
    assert re.search(r"recognition/w0 \d+ req", p.stdout) and "fleet, cell1: picked 1/1" in p.stderr
