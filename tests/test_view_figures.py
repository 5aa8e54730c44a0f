"""A figure recording (the paper's Fig. 14 panels): the cloud and the fitted models of each panel, each panel at its
own time, one second apart."""

from __future__ import annotations

import numpy as np

from common.se3 import make_T
from common.view import rrd_entities
from common.view.figures import FigureObject, Panel, write_figure


def test_fig14_figure_recording_holds_the_cloud_and_the_fits(tmp_path):
    pts = np.random.default_rng(0).normal([0.54, 0.0, 0.05], 0.02, size=(500, 3))
    cyl = FigureObject("cylinder_r30_l150", make_T(None, np.array([0.54, 0, 0.09])), "fit")
    panels = [Panel("fig14a", pts, (cyl, cyl)), Panel("fig14b", pts, (cyl,)), Panel("fig14c", pts, ())]
    moments = write_figure(tmp_path / "f.rrd", "Fig. 14", panels)
    assert [m[0] for m in moments] == ["fig14a", "fig14b", "fig14c"]
    assert moments[1][1] - moments[0][1] == 10**9
    assert {"/world/cloud", "/world/fits/0"} <= rrd_entities(tmp_path / "f.rrd")
