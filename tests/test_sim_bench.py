"""The sim bench runs and reports every figure; the physics scan mode moves the arm and comes back."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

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
    assert rep.duration_s == pytest.approx(core.world.data.time - t0)  # and says so
    assert rep.line_counts[0] >= 80  # one solved line a period at the cruise; the ramps add lines
    assert np.abs(core.world.robot.q - Q_WAIT).max() < 0.02


def test_a_physics_scan_can_stay_at_its_sweep_end_and_a_request_picks_the_mode():
    core = SimCore(SimConfig())  # placed by default
    t0 = core.world.data.time
    placed = core.scan(ScanRequest(viewpoints=("up",)))
    assert placed.duration_s == 0.0 and core.world.data.time == t0
    rep = core.scan(ScanRequest(viewpoints=("up", "front"), mode="physics", return_to_start=False))
    assert rep.ok and rep.duration_s > 2 * 80 * 0.025
    end = core.scanner.sweep(core.world, "front", core.world.scene.lrf.lines_per_view).q_rad[-1]
    assert np.abs(np.asarray(rep.q_final_rad) - end).max() < 0.02
    assert np.abs(core.world.robot.q - end).max() < 0.02


def test_a_scan_of_a_run_of_lines_sweeps_only_those_and_names_the_solved_lines():
    core = SimCore(SimConfig(scan_mode="physics"))
    n = core.world.scene.lrf.lines_per_view
    full = core.scan(ScanRequest(viewpoints=("up",), return_to_start=False))
    solved = core.scanner.sweep(core.world, "up", n).q_rad
    assert full.solved_counts == (n,) and np.allclose(full.solved_q_rad, solved, atol=1e-6)
    part = core.scan(ScanRequest(viewpoints=("up",), lines=((50, 30),), return_to_start=False))  # backwards
    assert part.ok and part.solved_counts == (n,)
    assert np.abs(np.asarray(part.q_first_rad) - solved[50]).max() < 1e-6
    assert np.abs(np.asarray(part.q_final_rad) - solved[30]).max() < 0.02  # it stays at the run's end
    assert 21 <= part.line_counts[0] < 0.5 * full.line_counts[0]  # a line a period, the ramps add a few
    assert len(part.points) < 0.5 * len(full.points)
    assert part.duration_s < 0.6 * full.duration_s  # 21 lines a period, not the view's 80
    bad = core.scan(ScanRequest(viewpoints=("up",), lines=((0, n),)))
    assert not bad.ok and f"{n} lines" in bad.reason
    with pytest.raises(ValueError, match="start at 0"):
        ScanRequest(viewpoints=("up",), lines=((-1, 3),))
    with pytest.raises(ValueError, match="one a view"):
        ScanRequest(viewpoints=("up", "front"), lines=((0, 3),))
