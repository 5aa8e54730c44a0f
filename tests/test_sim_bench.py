"""The sim bench runs and reports every figure; the physics scan mode moves the arm and comes back."""

from __future__ import annotations

import argparse

import numpy as np

from common.messages.sim import ScanRequest
from common.robot import Q_WAIT
from sim import bench
from sim.config import SimConfig
from sim.core import SimCore


def test_bench_reports_all_figures():
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    fig = bench.run(p.parse_args(["--scans", "1", "--piles", "1"]))
    for key in bench.GOALS:
        assert key in fig and np.isfinite(fig[key])
    assert fig["execute_held"] == "cyl_top"
    assert "scan" in bench.render(fig)


def test_physics_scan_mode_sweeps_through_physics_and_returns():
    core = SimCore(SimConfig(scan_mode="physics"))
    t0 = core.world.data.time
    rep = core.scan(ScanRequest(viewpoints=("up",)))
    assert rep.ok and len(rep.points) > 1000 and len(rep.T_base_sensor) == rep.line_counts[0]
    assert core.world.data.time - t0 > 80 * 0.025  # the sweep took physics time
    assert np.abs(core.world.robot.q - Q_WAIT).max() < 0.02
