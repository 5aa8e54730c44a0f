"""The lift escapes the fitted neighbours the held part overlaps at the grasp (fits a few mm off where parts
touch), and only those, only for its first ``escape_m``: the paper's top cylinder fitted into the two below."""

from __future__ import annotations

import math

import pytest

from common.messages.path import PathObject
from services.path.config import PathConfig
from services.path.core import plan_path
from services.path.inputs import default_catalogue
from services.path.scenarios import _lying, paper_objects, scenario_request


@pytest.fixture(scope="module")
def cat():
    return default_catalogue(None)


def _sunk(depth_m: float) -> list[PathObject]:
    """The paper's scene with the top cylinder fitted ``depth_m`` into the two it lies on."""
    objs = paper_objects()
    top = objs[2]
    p = top.T_base_object.position_m
    objs[2] = top.model_copy(update={"T_base_object": _lying(p[0], p[1], p[2] - depth_m, math.radians(110))})
    return objs


def test_a_lift_out_of_fitted_neighbours_it_overlaps_at_the_grasp_is_planned(cat):
    req = scenario_request(_sunk(0.010), "cyl_top", cat)  # 10 mm in: past the held part's 4 mm shrink
    refused = plan_path(req, PathConfig(escape_m=0.0), cat)
    assert not refused.ok and "lift" in refused.reason and "held:cyl_top hits cyl_" in refused.reason
    r = plan_path(req, PathConfig(), cat)
    assert r.ok, r.reason
    assert [s.name for s in r.segments][:4] == ["to_pregrasp", "approach", "close", "lift"]


def test_a_part_deeper_in_than_the_escape_distance_is_still_refused(cat):
    r = plan_path(scenario_request(_sunk(0.010), "cyl_top", cat), PathConfig(escape_m=0.002), cat)
    assert not r.ok and "lift" in r.reason
