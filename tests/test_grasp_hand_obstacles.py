"""The batched hand vs obstacles stage answers as the per-opening, per-check ``first_hits`` calls would."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.sim import BoxSpec
from common.parts import Catalogue
from common.se3 import quat_wxyz_to_matrix
from services.grasp.checks import hand_at, swept_hand
from services.grasp.hand_obstacles import PASSES, hand_obstacle_hits
from services.grasp.obstacles import FIRST_HIT_NONE, build_obstacles, first_hits, hand_shapes
from services.grasp.scenes import BENCH_MODELS, lying

CAT = Catalogue.from_specs(BENCH_MODELS)


def _sequential(T, opening, obstacles, target, include_lrf, pre_m):
    """The reference: each opening, each check in turn on the candidates the checks before left free."""
    n = len(T)
    out = [(FIRST_HIT_NONE, FIRST_HIT_NONE, "")] * n
    for op in np.unique(opening):
        for c, (swept, tgt, between) in enumerate(PASSES):
            sel = np.flatnonzero((opening == op) & np.array([o[0] == FIRST_HIT_NONE for o in out]))
            shapes, centres = hand_shapes(swept_hand(hand_at(float(op), include_lrf, 0.0), pre_m if swept else 0.0),
                                          with_between=between)
            Tc = T[sel]
            Ts = np.repeat(Tc[:, None], len(centres), axis=1)
            Ts[:, :, :3, 3] += np.einsum("nij,kj->nki", Tc[:, :3, :3], centres)
            ob, sh = first_hits(Ts, shapes, target if tgt else obstacles)
            for j, m, k in zip(sel.tolist(), ob.tolist(), sh.tolist(), strict=True):
                if m != FIRST_HIT_NONE:
                    out[j] = (c, m, shapes.names[k])
    return out


@pytest.mark.parametrize("with_bin", [False, True])
def test_batched_stage_matches_sequential_first_hits(with_bin):
    others = [("nb", CAT.get("cylinder"), lying(0.54, 0.07, 0.03)),
              ("nb2", CAT.get("square_pillar"), lying(0.5, -0.08, 0.02))]
    box = BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.3, 0.3), wall_height_m=0.1) if with_bin else None
    obstacles = build_obstacles(others, box, 0.0, 0.003)
    target = build_obstacles([("t", CAT.get("cylinder"), lying(0.54, 0.0, 0.03))], None, 0.0, 0.003)
    rng = np.random.default_rng(7)
    n = 400
    T = np.repeat(np.eye(4)[None], n, axis=0)
    T[:, :3, 3] = rng.uniform([0.35, -0.2, 0.03], [0.75, 0.2, 0.3], (n, 3))
    T[:, :3, :3] = [quat_wxyz_to_matrix(q / np.linalg.norm(q)) for q in rng.normal(size=(n, 4))]
    opening = rng.choice([0.03, 0.05, 0.08], n)
    hits = hand_obstacle_hits(T, opening, obstacles, target, True, 0.08)
    got = [(int(c), int(m), s) for c, m, s in zip(hits.check, hits.obstacle, hits.shape, strict=True)]
    ref = _sequential(T, opening, obstacles, target, True, 0.08)
    assert got == ref
    checks = {g[0] for g in got}
    assert {FIRST_HIT_NONE, 0, 1}.issubset(checks)  # free, hit by an obstacle, hit the target
    assert hand_obstacle_hits(T[:0], opening[:0], obstacles, target, True, 0.08).check.shape == (0,)
