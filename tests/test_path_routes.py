"""The paper's route search with a scripted checker: least-cost free route, sub-targets, pairs, caching."""

from __future__ import annotations

import numpy as np

from common.collision.results import CheckResult, Collision
from services.path.checker import BatchCheck
from services.path.routes import Via, search_route


class BoxInJointSpace:
    """Collides where joint 0 is in (lo, hi) and joint 1 < 0.5: a wall the route must go over (q1 high)."""

    def __init__(self, lo=0.4, hi=0.6):
        self.lo, self.hi, self.calls = lo, hi, 0

    def check(self, q):
        hit = self.lo < q[0] < self.hi and q[1] < 0.5
        return CheckResult.of([Collision("arm", "wall", "obstacle")] if hit else [])

    def check_many(self, Q):
        self.calls += 1
        for i, q in enumerate(Q):
            if self.check(q).collides:
                return BatchCheck(True, i, self.check(q), i + 1)
        return BatchCheck(False, -1, CheckResult.free(), len(Q))


S, G = np.zeros(6), np.r_[1.0, np.zeros(5)]


def test_direct_when_free():
    r = search_route(S, G, BoxInJointSpace(2, 3), [Via("up", np.r_[0.5, 1, 0, 0, 0, 0])], 0.05, 1.0)
    assert r.route.planner == "direct" and r.route.cost_rad == 1.0 and not r.blocked


def test_blocked_direct_goes_via_the_cheapest_free_sub_target():
    vias = [Via("far_up", np.r_[0.5, 2.0, 0, 0, 0, 0]), Via("up", np.r_[0.5, 1.0, 0, 0, 0, 0]),
            Via("low", np.r_[0.5, 0.2, 0, 0, 0, 0])]
    r = search_route(S, G, BoxInJointSpace(), vias, 0.05, 1.0)
    assert r.route.planner == "sub_target" and r.route.via == ("up",)
    assert r.route.cost_rad == 3.0
    assert r.blocked[0][0] == "direct" and any(label == "via low" for label, _ in r.blocked)
    assert not any(BoxInJointSpace().check(q).collides for q in r.route.samples)


def test_pairs_are_used_when_singles_are_blocked():
    chk = BoxInJointSpace()
    vias = [Via("a", np.r_[0.0, 1.0, 0, 0, 0, 0]), Via("b", np.r_[1.0, 1.0, 0, 0, 0, 0])]
    r = search_route(S, G, chk, vias, 0.05, 1.0)
    assert r.route.via == ("a", "b")
    assert search_route(S, G, BoxInJointSpace(), vias, 0.05, 1.0, use_pairs=False).route is None
