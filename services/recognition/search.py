"""Our search over a preprocessed scene: axis seeds, coarse and fine point-to-plane fits, verification,
pruning, greedy selection, then a joint refinement with exclusive point ownership and an axial search.
(The paper's search is ``paper.search_paper``.)"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from common.parts import CylinderModel, SquarePillarModel
from services.recognition.axial import axial_search
from services.recognition.config import SearchConfig
from services.recognition.freespace import FreeSpace, free_space, full_rays
from services.recognition.hypotheses import AxisModelInfo, axis_seeds
from services.recognition.icp import ModelCloud, refine
from services.recognition.joint import joint_refine
from services.recognition.nn import Index, row_norms
from services.recognition.nn import local_indices as _local
from services.recognition.ppf import PPFModel, ppf_hypotheses, screen_starts
from services.recognition.preprocess import Scene, estimate_normals, voxel_downsample
from services.recognition.prior import confirm_priors, near_prior, prior_starts, residue_mask
from services.recognition.select import Candidate, greedy_select, nms, prune_explained, same_object
from services.recognition.turns import axis_turns
from services.recognition.verify import evaluate, explained_mask, ray_set
from services.recognition.visibility import eq1_error_mm, visible_mask

__all__ = ["SearchOutcome", "axial_models", "search_robust"]


@dataclass
class SearchOutcome:
    """Selected candidates (not yet ordered) with the hypothesis counts and stage times [s]."""

    chosen: list[Candidate]
    tried: int = 0
    converged: int = 0
    under_threshold: int = 0
    skipped: int = 0
    times: dict[str, float] = field(default_factory=dict)


def _normals_at(points: np.ndarray, origins: np.ndarray, where: np.ndarray, radius_m: float,
                max_nn: int) -> np.ndarray:
    """``estimate_normals`` of the cloud at the points of the mask ``where`` (rows elsewhere: zero). Only the
    points within ``radius_m`` of those take part (all their neighbourhoods), so the normals are the same as
    over the whole cloud, at a fraction of the cost when the mask is small (a warm start's residue)."""
    if where.all():
        return estimate_normals(points, origins, radius_m, max_nn)
    out = np.zeros_like(points)
    if not where.any():
        return out
    _, d = Index(points[where]).nearest(points)
    sub = d <= radius_m * (1 + 1e-9)
    out[sub] = estimate_normals(points[sub], origins[sub], radius_m, max_nn)
    return out


def _eq1(mc: ModelCloud, T: np.ndarray, scene: Scene) -> float:
    """Eq. 1 over the Eq. 2 model points against the kept measured points [mm]."""
    q = mc.points @ T[:3, :3].T + T[:3, 3]
    return eq1_error_mm(q[visible_mask(q, mc.normals @ T[:3, :3].T, scene.viewpoints)], scene.full_index)


def _inside_fitted(mid: str, T: np.ndarray, cands: list[Candidate], model, max_angle_deg: float = 10,
                   max_shift_m: float = 0.045) -> bool:
    """Is the start's centre inside an already fitted candidate of the same model, with a similar axis and
    within ``max_shift_m`` of its centre along it (the fine stage's axial search covers such shifts)? A part
    that is not axial (no axial search) only when the start is that candidate's pose (within 10 mm and
    ``max_angle_deg``, modulo its symmetry): a wrong fit near a part must not keep its own starts away."""
    if type(model) not in (CylinderModel, SquarePillarModel):
        start = Candidate(mid, T, np.zeros(0, np.int64), 0.0, 0.0, 0.0)
        return any(same_object(start, c, 0.010, max_angle_deg, model.symmetry) for c in cands)
    for c in cands:
        if c.model_id == mid and abs(float(c.T[:3, 2] @ T[:3, 2])) > np.cos(np.radians(max_angle_deg)):
            p = (T[:3, 3] - c.T[:3, 3]) @ c.T[:3, :3]
            if abs(p[2]) < max_shift_m and model.signed_distance(p[None])[0] < 0:
                return True
    return False


def _coarse(hyps: list, models: dict, clouds: dict, scene: Scene, sp: np.ndarray, so: np.ndarray,
            cfg: SearchConfig, rng: np.random.Generator, cands: list[Candidate], out: SearchOutcome,
            known: list[Candidate] = ()) -> None:
    """Coarse point-to-plane fit of every start on the thinned cloud (sp, so); candidates appended. A start
    inside a candidate or a ``known`` (verified) object is skipped."""
    density = len(sp) / max(1, len(scene.points))  # thinned points per search point
    for mid, T in hyps:
        m, (mc, _) = models[mid], clouds[mid]
        if _inside_fitted(mid, T, [*cands, *known], m):
            out.skipped += 1  # a start inside an object already fitted converges onto it again
            continue
        near = _local(sp, T[:3, 3], m.bounding_radius_m + 0.015, len(sp), rng)
        if len(near) < 10:
            continue
        _, d0 = mc.index.nearest((sp[near] - T[:3, 3]) @ T[:3, :3])
        if (d0 < 2 * cfg.inlier_dist_m).sum() < 0.5 * cfg.min_inliers * density:
            out.skipped += 1  # hardly any measured point near the start's surface: nothing to converge to
            continue
        loc = near if len(near) <= cfg.coarse_max_points else np.sort(
            rng.choice(near, cfg.coarse_max_points, replace=False))
        out.tried += 1
        # a PPF start (a part that is not axial) is already within a feature step or two of its pose: a wide
        # first gate lets the neighbours of a crowded pile pull it away (30 mm slid a bracket 45 mm off)
        gate = cfg.coarse_gate_m if type(m) in (CylinderModel, SquarePillarModel) else cfg.ppf_gate_m
        fit = refine(mc, sp[loc], so[loc], T, cfg.coarse_iterations, gate, cfg.inlier_dist_m,
                     free_roll=m.symmetry.continuous_z)
        out.converged += int(fit.converged)
        out.under_threshold += int(fit.converged and _eq1(mc, fit.T, scene) < cfg.e_threshold_mm)
        ev = evaluate(m, mc, fit.T, scene.points, scene.normals, scene.origins, scene.viewpoints,
                      cfg.inlier_dist_m, None)
        if ev.n_explained >= cfg.min_inliers:
            cands.append(Candidate(mid, fit.T, ev.explained, ev.support, ev.see_through, ev.score))


def _swaps(cands: list[Candidate], infos: dict, scene: Scene) -> list[tuple[str, np.ndarray]]:
    """Starts for the other models in each candidate's place: same axis, centre moved along the mean
    measured normal by the difference of inradii (a pillar fitted on a cylinder's top sits higher than
    the cylinder's axis; a cylinder fitted on a pillar lower)."""
    out = []
    for c in cands:
        z = c.T[:3, 2]
        n = scene.normals[c.explained].mean(axis=0) if len(c.explained) else np.zeros(3)
        n -= (n @ z) * z
        if np.linalg.norm(n) < 1e-6:
            continue
        n /= np.linalg.norm(n)
        for mid, info in infos.items():
            if mid != c.model_id:
                T = c.T.copy()
                T[:3, 3] = c.T[:3, 3] - (info.r_in - infos[c.model_id].r_in) * n
                out.append((mid, T))
    return out


def _verified(mid: str, m, mc: ModelCloud, T: np.ndarray, scene: Scene, cfg: SearchConfig,
              rays: tuple[np.ndarray, ...]) -> Candidate | None:
    """The pose as a candidate when it passes the full verification (enough explained points, support, free
    space, not behind nor into the removed table or walls), else None."""
    ev = evaluate(m, mc, T, scene.points, scene.normals, scene.origins, scene.viewpoints, cfg.inlier_dist_m,
                  rays, scene.env_points, cfg.support_spacing_factor, scene.index)
    if (ev.n_explained >= cfg.min_inliers and ev.support >= cfg.min_support
            and ev.see_through <= cfg.max_see_through
            and not scene.behind_environment(T[:3, 3], 0.5 * m.bounding_radius_m)
            and not scene.penetrates_environment(mc.points @ T[:3, :3].T + T[:3, 3], cfg.penetration_depth_m)):
        return Candidate(mid, T, ev.explained, ev.support, ev.see_through, ev.score)
    return None


def _fine(cands: list[Candidate], models: dict, clouds: dict, scene: Scene, cfg: SearchConfig,
          rng: np.random.Generator, rays: tuple[np.ndarray, ...]) -> list[Candidate]:
    """Axial search and fine fit of each coarse candidate on the full cloud, then full verification."""
    fine: list[Candidate] = []
    for c in cands:
        m, (mc, mf) = models[c.model_id], clouds[c.model_id]
        loc = _local(scene.full_points, c.T[:3, 3], m.bounding_radius_m + 0.01, cfg.fine_max_points, rng)
        if len(loc) < 10:
            continue
        sl = _local(scene.points, c.T[:3, 3], m.bounding_radius_m + 0.03, len(scene.points), rng)
        T = axial_search(m, mc, c.T, scene.points[sl], scene.normals[sl], cfg.inlier_dist_m)
        gate = 0.015 if type(m) in (CylinderModel, SquarePillarModel) else cfg.mesh_fine_gate_m
        fit = refine(mf, scene.full_points[loc], scene.full_origins[loc], T, cfg.fine_iterations,
                     gate, cfg.inlier_dist_m, free_roll=m.symmetry.continuous_z)
        v = _verified(c.model_id, m, mc, fit.T, scene, cfg, rays)
        if v is not None:
            fine.append(v)
    return fine


def axial_models(models: dict) -> set[str]:
    """The models whose hypotheses come from their axis (``hypotheses.axis_seeds``) and whose fits are also
    searched along it (``axial``): the paper's cylinder and square pillar. Any other part (a user's mesh) is
    seeded by point-pair features (``ppf``), which assume no axis."""
    return {mid for mid, m in models.items() if type(m) in (CylinderModel, SquarePillarModel)}


def search_robust(scene: Scene, models: dict, clouds: dict, cfg: SearchConfig, max_objects: int,
                  seed: int, normal_radius_m: float = 0.012,
                  prior: list[tuple[str, np.ndarray]] = (), ppf: dict | None = None,
                  confirm: list[float] | None = None, region: np.ndarray | None = None) -> SearchOutcome:
    """Ours. ``clouds[model_id] = (coarse ModelCloud, fine ModelCloud)``; ``normal_radius_m``: the radius
    the scene normals were estimated with [m] (seeds of thin models reuse them); ``prior``: (model id,
    T_base_object) of the previous scan's detections, a warm start (``prior.py``; ``confirm``: the priors' Eq. 2
    errors [mm], and those that did not move keep their poses, ``prior.confirm_priors``; ``region``: a mask of
    the search points new parts are looked for among); empty: a cold search;
    ``ppf[model_id]``: the ``PPFModel`` of each model that is not axial (``axial_models``)."""
    out = SearchOutcome([])
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    axial = axial_models(models)
    infos = {mid: AxisModelInfo(m) for mid, m in models.items() if mid in axial}
    symmetries = {mid: m.symmetry for mid, m in models.items() if mid not in axial}

    def nms_(cands: list[Candidate]) -> list[Candidate]:
        return nms(cands, symmetries=symmetries)

    sp, so = voxel_downsample(scene.points, scene.origins, cfg.coarse_voxel_m) if len(scene.points) else (
        scene.points, scene.origins)
    env_p, env_o = voxel_downsample(scene.env_points, scene.env_origins, cfg.coarse_voxel_m) if len(
        scene.env_points) else (scene.env_points, scene.env_origins)
    rays = ray_set(np.vstack([sp, env_p]), np.vstack([so, env_o]))  # the removed table and walls were seen too
    t_fine, known = 0.0, []
    residue = np.ones(len(scene.points), bool)
    if prior and confirm:  # parts that did not move keep their poses: verified, e as before, no fit
        known, prior = confirm_priors(list(prior), list(confirm), models, clouds, scene, cfg, rays)
    fixed = {id(c) for c in known}
    if prior:  # warm start: the priors first, then the search only on what they leave unexplained
        pc: list[Candidate] = []
        _coarse(prior_starts(list(prior), models), models, clouds, scene, sp, so, cfg, rng, pc, out)
        if len(infos) > 1:
            _coarse(_swaps([c for c in pc if c.model_id in axial], infos, scene), models, clouds, scene, sp, so,
                    cfg, rng, pc, out)
        tf = time.perf_counter()
        known += [c for c in _fine(prune_explained(nms_(pc)), models, clouds, scene, cfg, rng, rays)
                  if near_prior(c, prior)]
        t_fine = time.perf_counter() - tf
    if known:
        residue = residue_mask(scene.points, known, models, clouds, 1.5 * cfg.inlier_dist_m, cfg.min_inliers,
                               2.5 * cfg.coarse_voxel_m)
    if region is not None:  # new parts only where the pile changed, and wherever a prior was not confirmed
        reach = max(m.bounding_radius_m for m in models.values()) + 0.03
        for _, T in prior:
            region = region | (row_norms(scene.points - T[:3, 3]) < reach)
        residue &= region
    share = residue.mean() if len(residue) else 0.0
    cands: list[Candidate] = []
    t_seed = 0.0
    if share > 0:
        seed_normals: dict[float, np.ndarray] = {}
        for info in infos.values():
            rad = float(np.clip(0.6 * info.r_in, 0.012, 0.03))
            if rad not in seed_normals:
                seed_normals[rad] = scene.normals if rad <= normal_radius_m else _normals_at(
                    scene.points, scene.origins, residue, rad, 60)
        # round 1 seeds on every point; round 2, per model, on the points no candidate of that model explains
        # (objects half hidden under others, next to clutter that rounds their offset neighbourhoods, or
        # claimed by a look-alike of the other model), with a laxer shape test
        todo = {mid: residue.copy() for mid in models}
        n1 = cfg.seeds_per_model if share == 1 else max(3, int(np.ceil(cfg.seeds_per_model * share)))
        for n_seeds, flatness, spacing in ((n1, 0.35, cfg.seed_spacing_m),
                                           (n1 // 2, 0.6, 1.5 * cfg.seed_spacing_m)):
            ts = time.perf_counter()
            hyps = []
            for mid, info in infos.items():
                idx = np.flatnonzero(todo[mid])
                if len(idx) < cfg.min_inliers:
                    continue
                nrm = seed_normals[float(np.clip(0.6 * info.r_in, 0.012, 0.03))]
                hyps += [(mid, T) for T in axis_seeds(scene.points[idx], nrm[idx], info, n_seeds, rng,
                                                      spacing_m=spacing, max_seeds=cfg.max_seeds,
                                                      max_flatness=flatness)]
            ppf_hyps = []
            for mid in sorted(models.keys() - axial):  # round 2 on what no candidate of the model explains
                ppf_hyps += ppf_hypotheses(mid, ppf[mid], scene, todo[mid], cfg.ppf_refs if n_seeds == n1 else
                                            cfg.ppf_refs // 2, cfg, rng)
            hyps += screen_starts(ppf_hyps, clouds, sp, models, cfg.ppf_starts, 2 * cfg.inlier_dist_m, rng,
                            cfg.ppf_starts_extra, cfg.ppf_starts_floor)
            t_seed += time.perf_counter() - ts
            _coarse(hyps, models, clouds, scene, sp, so, cfg, rng, cands, out, known)
            cands = prune_explained(nms_(cands))
            for mid in models:
                todo[mid][:] = residue
            for c in cands:
                todo[c.model_id][c.explained] = False
        if len(infos) > 1:  # each look-alike gets the other axial models tried in its place
            _coarse(_swaps([c for c in cands if c.model_id in axial], infos, scene), models, clouds, scene, sp,
                    so, cfg, rng, cands, out, known)
            cands = prune_explained(nms_(cands))
        cands = [c for mid in models for c in [c for c in cands if c.model_id == mid][: cfg.max_candidates]]
    t2 = time.perf_counter()
    fine = nms_(known + _fine(cands, models, clouds, scene, cfg, rng, rays))
    t3 = time.perf_counter()
    out.chosen = greedy_select(fine, models, cfg.min_inliers, cfg.max_penetration, max_objects)
    mesh = [c for c in out.chosen if c.model_id not in axial and id(c) not in fixed]
    if mesh:  # a part of any shape: its turns tried, and the raw cloud's free-space test decides
        full = full_rays(scene)
        judged = {id(c): _turned(c, models[c.model_id], clouds[c.model_id], scene, sp, so, cfg, rng, rays, full,
                                      (ppf or {}).get(c.model_id))
                  for c in mesh}
        out.chosen = [judged[id(c)][0] if id(c) in judged else c for c in out.chosen]
    t4 = time.perf_counter()
    out.chosen = joint_refine(out.chosen, models, clouds, scene, cfg, rng, fixed)
    if mesh:  # the refit poses judged again: a fit the sensor saw through is no detection
        out.chosen = [c for c in out.chosen if c.model_id in axial or id(c) in fixed or free_space(
            models[c.model_id], clouds[c.model_id][1], c.T, full, cfg.free_space_margin_m,
            cfg.free_space_near_m).share <= cfg.max_free_space_share]
    out.times = {"hypotheses_s": t_seed, "coarse_s": t2 - t0 - t_seed - t_fine,
                 "fine_s": t_fine + t3 - t2 + time.perf_counter() - t4, "select_s": t4 - t3}
    return out


def _turned(c: Candidate, model, clouds: tuple[ModelCloud, ModelCloud], scene: Scene, sp: np.ndarray,
            so: np.ndarray, cfg: SearchConfig, rng: np.random.Generator, rays: tuple[np.ndarray, ...],
            full: tuple[np.ndarray, ...], ppf: PPFModel | None = None) -> tuple[Candidate, FreeSpace]:
    """The fit, or the turn of it (``turns.axis_turns``: half and quarter turns about its model axes) that,
    refitted, the raw cloud prefers (``freespace``: more points confirmed, fewer rays seen through it),
    with that test's figures. A part fitted end for end or with one arm where another is explains most
    points within the inlier distance too, and only a comparison with the turned pose tells the two apart.
    The turns that explain the most points as they are (``turns_refitted`` of them) get a coarse fit on the
    fit's own points; those that then explain nearly as much as the fit (the cheap score), the fine fit and
    the full verification; the one the free-space test scores highest replaces the fit when it beats it by
    ``turn_margin``."""
    mc, mf = clouds
    w = cfg.free_space_weight

    def judge(T: np.ndarray) -> FreeSpace:
        return free_space(model, mf, T, full, cfg.free_space_margin_m, cfg.free_space_near_m)

    own_test = judge(c.T)
    if len(c.explained) < 10 or cfg.turns_refitted == 0:
        return c, own_test
    # the turns are fitted to the points the fit explains, the part's own: a neighbour's surface within the
    # gate pulls a turned start (17 deg off) into a local minimum of its own
    own = c.explained if len(c.explained) <= 2 * cfg.coarse_max_points else np.sort(
        rng.choice(c.explained, 2 * cfg.coarse_max_points, replace=False))
    own_p, own_o = scene.points[own], scene.origins[own]

    def cheap(T: np.ndarray) -> float:
        return evaluate(model, mc, T, scene.points, scene.normals, scene.origins, scene.viewpoints,
                        cfg.inlier_dist_m, None).score

    # every turn scored as it is, by the points it explains (no fit: a grid lookup each), the best few
    # refitted: a turn is the true pose only up to the fit's error (10-15 deg on the T-pipes seen)
    near = _local(scene.points, c.T[:3, 3], model.bounding_radius_m + cfg.inlier_dist_m, len(scene.points), rng)
    turns = axis_turns(model.symmetry)
    gain = []
    for G in turns:
        T0 = c.T.copy()
        T0[:3, :3] = c.T[:3, :3] @ G
        ok, d = explained_mask(mc, T0, scene.points[near], scene.normals[near], cfg.inlier_dist_m)
        gain.append(float(np.sum(1.0 - (d[ok] / cfg.inlier_dist_m) ** 2)))
    base = cheap(c.T)
    best, best_test = c, own_test
    starts = []
    for k in np.argsort(-np.asarray(gain), kind="stable")[:cfg.turns_refitted]:
        T0 = c.T.copy()
        T0[:3, :3] = c.T[:3, :3] @ turns[k]
        starts.append((T0, own_p, own_o, cfg.coarse_gate_m))
    if own_test.share > cfg.rescue_share and ppf is not None:
        # seen through: maybe a local minimum no turn leaves (a bolt 20 mm along from where it lies): the
        # point pairs around the fit vote again, on every point there, and their best starts are refitted
        around = row_norms(scene.points - c.T[:3, 3]) < model.bounding_radius_m + cfg.inlier_dist_m
        hyps = ppf_hypotheses(c.model_id, ppf, scene, around, cfg.rescue_refs, cfg, rng)
        hyps = screen_starts(hyps, {c.model_id: clouds}, sp, {c.model_id: model}, cfg.rescue_starts,
                       2 * cfg.inlier_dist_m, rng)
        for _, T0 in hyps:
            loc = _local(sp, T0[:3, 3], model.bounding_radius_m + 0.015, cfg.coarse_max_points, rng)
            starts.append((T0, sp[loc], so[loc], cfg.ppf_gate_m))
    for T0, fit_p, fit_o, gate in starts:
        if len(fit_p) < 10:
            continue
        T = refine(mc, fit_p, fit_o, T0, cfg.coarse_iterations, gate, cfg.inlier_dist_m,
                   free_roll=model.symmetry.continuous_z).T
        if cheap(T) < cfg.turn_cheap_share * base:
            continue  # explains clearly less than the fit: not worth a fine fit
        loc = _local(scene.full_points, T[:3, 3], model.bounding_radius_m + 0.01, cfg.turn_fine_points, rng)
        T = refine(mf, scene.full_points[loc], scene.full_origins[loc], T, cfg.fine_iterations, cfg.mesh_fine_gate_m,
                   cfg.inlier_dist_m, free_roll=model.symmetry.continuous_z).T
        v = _verified(c.model_id, model, mc, T, scene, cfg, rays)
        if v is None or np.isin(c.explained, v.explained).mean() < cfg.turn_overlap:
            continue  # unverified, or gone over to a neighbour (whose points it may explain better)
        test = judge(v.T)
        if test.score(w) > best_test.score(w) + cfg.turn_margin * abs(own_test.score(w)):
            best, best_test = v, test
    return best, best_test
