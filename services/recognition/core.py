"""Recognition core: validate a RecognizeRequest, preprocess, search, report (pure, deterministic given a seed).

Expected failures (empty or non-finite clouds, unknown model ids, oversize clouds) come back as
``RecognizeReply(ok=False, reason=...)``.
"""

from __future__ import annotations

import json
import time
from functools import lru_cache

import numpy as np

from common.errors import GeometryError
from common.messages.base import Pose
from common.messages.recognition import (
    Detection,
    Fit,
    HypothesisCounts,
    RecognizeReply,
    RecognizeRequest,
    StageTimings,
)
from common.parts import load_catalogue, model_from_spec
from services.recognition.config import RecognitionConfig
from services.recognition.icp import ModelCloud
from services.recognition.paper import search_paper
from services.recognition.ppf import PPFModel
from services.recognition.preprocess import merge_scans, preprocess
from services.recognition.search import axial_models, search_robust
from services.recognition.visibility import visible_mask

__all__ = ["catalogue_specs", "prepare", "recognize"]


@lru_cache(maxsize=64)
def _model_and_clouds(key: str, spec_json: str, coarse_m: float, fine_m: float):
    model = model_from_spec(json.loads(spec_json), key)
    k = 4 if axial_models({key: model}) else 12
    return model, (ModelCloud.sample(model, coarse_m, 0, k=k), ModelCloud.sample(model, fine_m, 0, k=k))


def _load(model_id: str, spec: dict, cfg: RecognitionConfig):
    return _model_and_clouds(model_id, json.dumps(spec, sort_keys=True), cfg.search.model_spacing_m,
                             cfg.search.fine_spacing_m)


@lru_cache(maxsize=64)
def _ppf_model(key: str, spec_json: str, factor: float) -> PPFModel:
    model = model_from_spec(json.loads(spec_json), key)
    return PPFModel.build(model, float(np.clip(factor * 2 * model.bounding_radius_m, 0.003, 0.01)))


def _load_ppf(model_id: str, spec: dict, cfg: RecognitionConfig) -> PPFModel:
    return _ppf_model(model_id, json.dumps(spec, sort_keys=True), cfg.search.ppf_spacing_factor)


def prepare(model_specs: dict[str, dict], cfg: RecognitionConfig) -> None:
    """Build (and cache) the model clouds and lookup grids of these models ahead of the first request
    (about 0.1-0.3 s per model); ``recognize`` would otherwise do it on first use."""
    for mid, spec in model_specs.items():
        model = _load(mid, spec, cfg)[0]
        if mid not in axial_models({mid: model}):
            _load_ppf(mid, spec, cfg)


@lru_cache(maxsize=8)
def catalogue_specs(path: str | None = None) -> dict[str, dict]:
    """Model id -> spec of the catalogue file (None: common/parts/catalogue.json)."""
    cat = load_catalogue(path)
    return {mid: cat.spec(mid) for mid in cat.ids}


def _fail(reason: str, req: RecognizeRequest, **kw) -> RecognizeReply:
    return RecognizeReply(request_id=req.request_id, ok=False, reason=reason, **kw)


def recognize(req: RecognizeRequest, cfg: RecognitionConfig) -> RecognizeReply:
    """Find the requested models in the request's scans; detections ordered upper first."""
    t_start = time.perf_counter()
    try:
        catalogue = {**catalogue_specs(cfg.catalogue_path), **cfg.models, **req.models}
    except GeometryError as exc:
        return _fail(f"cannot load the model catalogue: {exc}", req)
    unknown = [m for m in req.model_ids if m not in catalogue]
    if unknown:
        return _fail(f"unknown model id(s) {unknown}; known: {sorted(catalogue)}", req)
    try:
        loaded = {m: _load(m, catalogue[m], cfg) for m in dict.fromkeys(req.model_ids)}
    except (GeometryError, TypeError, ValueError) as exc:
        return _fail(f"bad model spec: {exc}", req)
    models = {m: v[0] for m, v in loaded.items()}
    clouds = {m: v[1] for m, v in loaded.items()}
    pts, org = merge_scans([(s.points, s.origins) for s in req.scans])
    n_in = len(pts)
    for s in req.scans:
        if len(s.points) != len(s.origins):
            return _fail(f"a scan has {len(s.points)} points but {len(s.origins)} origins", req, n_points_in=n_in)
    if n_in == 0:
        return _fail("empty cloud: no points in any scan", req)
    if n_in > cfg.preprocess.max_points:
        return _fail(f"cloud of {n_in} points is over the limit of {cfg.preprocess.max_points}", req,
                     n_points_in=n_in)
    bad = ~np.isfinite(pts).all(axis=1) | ~np.isfinite(org).all(axis=1)
    if bad.any():
        return _fail(f"{int(bad.sum())} of {n_in} points or origins are NaN or infinite", req, n_points_in=n_in)
    ext = sorted(2 * np.asarray([m.half_extents_m for m in models.values()]).max(axis=0))[::-1]
    seed = cfg.seed if req.seed is None else req.seed
    pre = cfg.preprocess
    if req.crop_min_m is not None or req.crop_max_m is not None:
        pre = pre.model_copy(update={"crop_min_m": req.crop_min_m, "crop_max_m": req.crop_max_m})
    scene = preprocess(pts, org, pre, (float(ext[0]), float(ext[1])), seed)
    t_pre = time.perf_counter() - t_start
    mode = cfg.mode if req.mode == "default" else req.mode
    if len(scene.points) < 10:
        return _fail(f"only {len(scene.points)} points left after preprocessing", req, n_points_in=n_in,
                     n_points_used=len(scene.full_points), mode=mode)
    if mode == "paper":
        out = search_paper(scene, models, clouds, cfg.search, req.max_objects, seed, cfg.preprocess.normal_radius_m,
                           req.paper_seeding)
    else:
        prior = [(d.model_id, d.T_base_object.to_matrix()) for d in req.prior]
        ppf = {m: _load_ppf(m, catalogue[m], cfg) for m in models.keys() - axial_models(models)}
        region = None
        if req.search_boxes_m:  # only where the caller says the pile changed
            lo, hi = (np.asarray([b[k] for b in req.search_boxes_m], dtype=float) for k in (0, 1))
            region = ((scene.points[:, None, :] >= lo[None]) & (scene.points[:, None, :] <= hi[None])).all(-1).any(1)
        out = search_robust(scene, models, clouds, cfg.search, req.max_objects, seed,
                            cfg.preprocess.normal_radius_m, prior, ppf,
                            [d.e_mm for d in req.prior] if req.confirm_prior else None, region)
    dets = []
    for c in sorted(out.chosen, key=lambda c: -c.T[2, 3]):
        m, mf = models[c.model_id], clouds[c.model_id][1]
        q = mf.points @ c.T[:3, :3].T + c.T[:3, 3]
        vis = visible_mask(q, mf.normals @ c.T[:3, :3].T, scene.viewpoints)
        _, d = scene.full_index.nearest(q[vis])
        e_mm = float(d.mean() * 1000) if len(d) else float("inf")
        dets.append(Detection(
            model_id=c.model_id, T_base_object=Pose.from_matrix(m.canonical_pose(c.T)), e_mm=e_mm,
            n_model_points=int(vis.sum()), inlier_fraction=float((d < cfg.search.inlier_dist_m).mean())
            if len(d) else 0.0, n_explained=len(c.explained), see_through=float(c.see_through)))
    fits = [Fit(model_id=f.model_id, T_base_object=Pose.from_matrix(f.T), e_mm=f.e_mm, n_model_points=f.n_used,
                converged=f.converged, under_threshold=f.under_threshold)
            for f in getattr(out, "fits", [])] if req.report_fits else []
    timings = StageTimings(preprocess_s=t_pre, total_s=time.perf_counter() - t_start, **out.times)
    return RecognizeReply(request_id=req.request_id, detections=dets, timings=timings, mode=mode,
                          counts=HypothesisCounts(tried=out.tried, converged=out.converged,
                                                  under_threshold=out.under_threshold), fits=fits,
                          n_points_in=n_in, n_points_used=len(scene.full_points))
