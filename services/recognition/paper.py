"""The paper's recognition, kept reproducible as ``mode="paper"`` (section 2.3, section 3.1): random starts,
point-to-point ICP of the model onto the measured points using only the model points that face a viewpoint
(Eq. 2, recomputed as the pose changes), e by Eq. 1, results under the threshold (10 mm, the LRF class)
kept. Counts are reported as the paper does (tried / converged / under the threshold: its 36 / 11)."""

from __future__ import annotations

import time

import numpy as np

from services.recognition.config import SearchConfig
from services.recognition.hypotheses import random_starts
from services.recognition.icp import icp_paper
from services.recognition.preprocess import Scene
from services.recognition.search import SearchOutcome
from services.recognition.select import Candidate, nms, prune_explained
from services.recognition.verify import evaluate

__all__ = ["search_paper"]


def search_paper(scene: Scene, models: dict, clouds: dict, cfg: SearchConfig, max_objects: int,
                 seed: int, normal_radius_m: float = 0.012) -> SearchOutcome:
    """The paper's method: random starts, ICP with Eq. 2, keep results under the e threshold."""
    out = SearchOutcome([])
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    starts = [(mid, T) for mid in models for T in random_starts(scene.points, cfg.paper_starts, rng)]
    out.tried = len(starts)
    t1 = time.perf_counter()
    cands: list[Candidate] = []
    for mid, T in starts:
        mc = clouds[mid][0]
        T, e, _, conv = icp_paper(mc, scene.full_index, T, scene.viewpoints, cfg.paper_iterations)
        out.converged += int(conv)
        if conv and e < cfg.e_threshold_mm:
            out.under_threshold += 1
            ev = evaluate(models[mid], mc, T, scene.points, scene.normals, scene.origins, scene.viewpoints,
                          cfg.inlier_dist_m, None)
            cands.append(Candidate(mid, T, ev.explained, ev.support, ev.see_through, -e))
    t2 = time.perf_counter()
    # results that converged on the same object (the paper's "6 on the upper object, 5 on the lower ones")
    # are one detection: the best e of each group of results explaining mostly the same points
    out.chosen = prune_explained(nms(cands, 0.03, 20.0), 0.5, 0.5)[:max_objects]
    out.times = {"hypotheses_s": t1 - t0, "coarse_s": t2 - t1, "select_s": time.perf_counter() - t2}
    return out
