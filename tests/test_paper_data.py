"""The paper's published figures as data: the reading of its angles and frame that ``binpick paper`` relies on."""

from __future__ import annotations

import math

import numpy as np

from common.paper_data import FIG14, SETUP, TABLE1, TABLE2, TARGETS, paper_table_z_m
from common.se3 import rot_x, rot_y, rot_z


def _axis(p) -> np.ndarray:
    R = rot_z(math.radians(p.th_z_deg)) @ rot_y(math.radians(p.th_y_deg)) @ rot_x(math.radians(p.th_x_deg))
    return R[:, 2]


def test_the_figures_quoted_by_the_issue():
    assert (FIG14.converged, FIG14.under_threshold, FIG14.on_upper, FIG14.on_lower) == (36, 11, 6, 5)
    assert FIG14.local_minima == FIG14.converged - FIG14.on_upper - FIG14.on_lower
    assert (FIG14.e_matched_upper_mm, FIG14.e_matched_lower_mm, FIG14.e_unmatched_mm) == (7.2, 9.6, 12.3)
    assert TABLE1["first"][:6] == (540, 7, 83, -93, -108, 32)
    assert TABLE2["second"].e_mm == 8.3 and TABLE2["third"].e_mm == 7.8
    assert SETUP.points == 9000 and SETUP.e_threshold_mm == SETUP.lrf_precision_mm == 10


def test_read_as_rz_ry_rx_of_the_axis_the_tables_are_fig_12():
    a = {k: _axis(p) for k, p in TARGETS.items()}
    for v in a.values():  # every axis lies within the paper's recognition error of horizontal
        assert abs(v[2]) < math.sin(math.radians(7))
    assert abs(a["second"] @ a["third"]) > math.cos(math.radians(3))  # the two lower ones parallel
    assert abs(a["first"] @ a["second"]) < math.cos(math.radians(75))  # the upper one across them


def test_the_paper_frame_sits_13_mm_above_the_table():
    z = paper_table_z_m(0.03)
    assert abs(z - (-0.0133)) < 0.0002
    # each target's z then matches its resting height within the paper's e (about 10 mm)
    for p in TARGETS.values():
        rest = 0.09 if p.lying_on == "two cylinders" else 0.03
        assert abs(p.z_mm / 1000 - z - rest) < 0.010
