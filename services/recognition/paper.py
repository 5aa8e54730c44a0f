"""The paper's recognition, kept reproducible as ``mode="paper"`` (section 2.3, section 3.1): random starts,
point-to-point ICP of the model onto the measured points using only the model points that face a viewpoint
(Eq. 2, recomputed as the pose changes), e by Eq. 1, results under the threshold (10 mm, the LRF class)
kept. Counts are reported as the paper does (tried / converged / under the threshold: its 36 / 11), and every
start's fit on request (what Fig. 14 classifies).

``seeding="axis"`` starts the same ICP from the robust mode's axis seeds instead (``hypotheses.axis_seeds``,
with the normals its round 1 uses): everything else as published, so the difference is the seeding's alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from services.recognition.config import SearchConfig
from services.recognition.hypotheses import AxisModelInfo, axis_seeds, random_starts
from services.recognition.icp import icp_paper
from services.recognition.preprocess import Scene, estimate_normals
from services.recognition.search import SearchOutcome
from services.recognition.select import Candidate, nms, prune_explained
from services.recognition.verify import evaluate

__all__ = ["PaperFit", "PaperOutcome", "search_paper"]


@dataclass(frozen=True)
class PaperFit:
    """Where one start ended: model, pose (4x4, base), e [mm] (Eq. 1), N (Eq. 2), converged, under threshold."""

    model_id: str
    T: np.ndarray
    e_mm: float
    n_used: int
    converged: bool
    under_threshold: bool


@dataclass
class PaperOutcome(SearchOutcome):
    """``SearchOutcome`` with every start's fit."""

    fits: list[PaperFit] = field(default_factory=list)


def _axis_starts(scene: Scene, model, cfg: SearchConfig, rng: np.random.Generator,
                 normal_radius_m: float) -> list[np.ndarray]:
    """The robust mode's round-1 axis seeds of one model: normals over the radius it seeds with."""
    info = AxisModelInfo(model)
    rad = float(np.clip(0.6 * info.r_in, 0.012, 0.03))
    normals = scene.normals if rad <= normal_radius_m else estimate_normals(scene.points, scene.origins, rad, 60)
    return axis_seeds(scene.points, normals, info, cfg.seeds_per_model, rng, spacing_m=cfg.seed_spacing_m,
                      max_seeds=cfg.max_seeds, max_flatness=0.35)


def search_paper(scene: Scene, models: dict, clouds: dict, cfg: SearchConfig, max_objects: int,
                 seed: int, normal_radius_m: float = 0.012, seeding: str = "random") -> PaperOutcome:
    """The paper's method: starts (random, or ``seeding="axis"``), ICP with Eq. 2, keep results under the e
    threshold."""
    out = PaperOutcome([])
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    if seeding == "axis":
        starts = [(mid, T) for mid in models for T in _axis_starts(scene, models[mid], cfg, rng, normal_radius_m)]
    else:
        starts = [(mid, T) for mid in models for T in random_starts(scene.points, cfg.paper_starts, rng)]
    out.tried = len(starts)
    t1 = time.perf_counter()
    cands: list[Candidate] = []
    for mid, T in starts:
        mc = clouds[mid][0]
        T, e, n_used, conv = icp_paper(mc, scene.full_index, T, scene.viewpoints, cfg.paper_iterations)
        under = conv and e < cfg.e_threshold_mm
        out.converged += int(conv)
        if np.isfinite(e):
            out.fits.append(PaperFit(mid, T, e, n_used, conv, under))
        if under:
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
