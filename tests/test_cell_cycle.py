"""Cycle time (services.cell.cycle): robot time divided into phases at the plan's segment times, failed cycles
charged to the next pick, picks per hour over all the time spent."""

from __future__ import annotations

import pytest

from common.messages.cell import CycleTimes
from common.messages.path import PathReply, PathSegment
from services.cell.cycle import CycleClock, cycle_figures, per_pick
from services.cell.trajectory import part_phases


def _plan() -> PathReply:
    spans = [("to_pregrasp", 0, 1.0), ("approach", 1.0, 1.5), ("close", 1.5, 2.1), ("lift", 2.1, 2.6),
             ("to_place", 2.6, 4.0), ("open", 4.0, 4.4), ("retreat", 4.4, 4.8), ("to_wait", 4.8, 6.0)]
    segs = [PathSegment(name=n, planner="direct", q_start_rad=(0,) * 6, q_end_rad=(0,) * 6, t_start_s=a, t_end_s=b)
            for n, a, b in spans]
    return PathReply(times_s=(0.0, 6.0), q_rad=[[0.0] * 6, [0.0] * 6], segments=segs)


def test_each_part_is_divided_at_the_plan_and_its_settling_goes_to_its_last_phase():
    pick, transfer, release = part_phases(_plan())
    clock = CycleClock()
    clock.add(2.2, pick)  # 2.1 planned + 0.1 settling
    clock.add(2.0, transfer)
    clock.add(2.1, release)
    clock.add(3.0, [("scan", 0.0)])
    clock.compute_s = 0.4
    c = clock.close(1, True)
    assert c.approach_s == pytest.approx(1.5) and c.close_s == pytest.approx(0.7)
    assert c.lift_s == pytest.approx(0.5) and c.transfer_s == pytest.approx(1.5)
    assert c.release_s == pytest.approx(0.4) and c.return_s == pytest.approx(1.7)
    assert c.scan_s == 3.0 and c.compute_wait_s == pytest.approx(0.4)
    assert c.total_s == pytest.approx(2.2 + 2.0 + 2.1 + 3.0 + 0.4)
    assert clock.close(2, False).total_s == 0.0  # the clock starts over


def test_a_stopped_part_gives_its_phases_only_the_time_it_ran():
    clock = CycleClock()
    clock.add(1.2, part_phases(_plan())[0])
    c = clock.close(1, False)
    assert c.approach_s == pytest.approx(1.2) and c.close_s == 0.0


def test_a_cycle_without_a_pick_is_charged_to_the_next_and_picks_per_hour_count_all_time():
    cycles = [CycleTimes(cycle=1, scan_s=2.0, approach_s=1.0, compute_wait_s=0.5, picked=False),
              CycleTimes(cycle=2, scan_s=1.0, approach_s=1.0, transfer_s=2.0, compute_wait_s=0.5, picked=True),
              CycleTimes(cycle=3, scan_s=1.0, approach_s=1.0, transfer_s=1.0, picked=True),
              CycleTimes(cycle=4, scan_s=1.0, picked=False)]  # the last scan finds nothing
    picks = per_pick(cycles)
    assert [p.total_s for p in picks] == pytest.approx([8.0, 3.0])
    f = cycle_figures([cycles])
    assert f["cycle_s"]["median"] == pytest.approx(5.5)
    assert f["picks_per_hour"] == pytest.approx(3600 * 2 / 12.0)
    assert f["cycle_phase_median_s"]["scan"] == pytest.approx(2.0)
