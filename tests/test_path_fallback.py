"""The OMPL RRTConnect fallback: bounded in time, same checker, re-checked densely, reported as such."""

from __future__ import annotations

import time

import numpy as np

from services.path.config import PathConfig
from services.path.fallback import rrt_connect
from services.path.pick import Budget, plan_route_segment
from tests.test_path_routes import BoxInJointSpace

S, G = np.zeros(6), np.r_[1.0, np.zeros(5)]


def test_rrt_connect_goes_around_the_wall_in_time():
    chk = BoxInJointSpace()
    t0 = time.perf_counter()
    fb = rrt_connect(S, G, chk, 1.0, 1, 0.05, 1.0)
    assert time.perf_counter() - t0 < 1.5
    assert fb.route is not None and fb.route.planner == "ompl", fb.reason
    assert not any(chk.check(q).collides for q in fb.route.samples)
    np.testing.assert_allclose(fb.route.samples[0], S)
    np.testing.assert_allclose(fb.route.samples[-1], G)


def test_an_impossible_query_fails_within_the_bound():
    class Never(BoxInJointSpace):
        def check(self, q):
            return super().check(np.r_[0.5, 0.0, q[2:]]) if q[0] > 0.3 else super().check(q)

    t0 = time.perf_counter()
    fb = rrt_connect(S, G, Never(), 0.2, 1, 0.05, 1.0)
    assert fb.route is None and "no path" in fb.reason and time.perf_counter() - t0 < 0.6


def test_route_segment_falls_back_only_with_budget():
    cfg = PathConfig(fallback_time_s=1.0)
    off = plan_route_segment("to_pregrasp", S, G, BoxInJointSpace(), [], cfg, Budget(1.0, False))
    assert off.reason.startswith("no free route")
    budget = Budget(1.0, True)
    on = plan_route_segment("to_pregrasp", S, G, BoxInJointSpace(), [], cfg, budget)
    assert on.planner == "ompl" and budget.calls == 1 and 0 < budget.used_s <= 1.2
