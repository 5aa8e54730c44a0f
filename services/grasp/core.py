"""``plan_grasps(request, cfg) -> GraspReply``: the pure entry point of the grasp service (phase 3).

Bad input that is still a valid message (an unknown target id or model id, duplicate object ids, an empty
or non-finite cloud, a cloud over the size limit) is answered ``ok=False`` with the reason; no exception
leaves this function for expected failures. Deterministic: no randomness.
"""

from __future__ import annotations

import json
import time
from functools import lru_cache

import numpy as np

from common.errors import BinpickError
from common.messages.base import Pose
from common.messages.grasp import (
    PATTERN_NAMES,
    REJECTION_REASONS,
    Grasp,
    GraspReply,
    GraspRequest,
    GraspTimings,
    Rejections,
)
from common.parts import Catalogue, load_catalogue
from services.grasp.checks import in_walls
from services.grasp.config import GraspConfig
from services.grasp.search import search
from services.grasp.types import SearchResult, Target

__all__ = ["plan_grasps", "reply_from_search"]


@lru_cache(maxsize=4)
def _catalogue(path: str | None) -> Catalogue:
    return load_catalogue(path)


@lru_cache(maxsize=16)
def _overrides(specs_json: str) -> Catalogue:
    return Catalogue.from_specs(json.loads(specs_json))


def _model(model_id: str, req: GraspRequest, cfg: GraspConfig):
    if model_id in req.models:
        return _overrides(json.dumps(req.models, sort_keys=True)).get(model_id)
    return _catalogue(cfg.catalogue).get(model_id)


def _fail(req: GraspRequest, reason: str, t0: float) -> GraspReply:
    return GraspReply(ok=False, reason=reason, target_id=req.target_id,
                      timings=GraspTimings(total_s=time.perf_counter() - t0))


def _target(req: GraspRequest, cfg: GraspConfig) -> Target:
    """The search input; raises ``BinpickError`` (caught by the caller) naming the bad value."""
    ids = [o.object_id for o in req.objects]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise BinpickError(f"objects: duplicate object ids {dup}")
    if req.target_id not in ids:
        raise BinpickError(f"unknown target id '{req.target_id}'; objects: {', '.join(ids)}")
    cloud = np.asarray(req.cloud)  # float32 as received; the checks crop it before converting
    if len(cloud) == 0:
        raise BinpickError("the scene cloud is empty: the hand cannot be checked against the scene")
    if len(cloud) > cfg.max_points:
        raise BinpickError(f"the scene cloud has {len(cloud)} points, over the limit of {cfg.max_points}")
    if not np.isfinite(cloud).all():
        raise BinpickError(f"cloud[{int(np.flatnonzero(~np.isfinite(cloud).all(axis=1))[0])}] is not finite")
    target, others = None, []
    for o in req.objects:
        entry = (o.object_id, _model(o.model_id, req, cfg), o.T_base_object.to_matrix())
        if o.object_id == req.target_id:
            target = entry
        else:
            others.append(entry)
    table = cfg.table_z_m if req.table_z_m is None else req.table_z_m
    return Target(target[0], target[1], target[2], others, cloud, req.bin, table)


def reply_from_search(req: GraspRequest, res: SearchResult, pre_m: float, max_records: int) -> GraspReply:
    """The reply message of a search result."""
    c = res.cands
    grasps = []
    for a in res.accepted:
        i = a.candidate
        T = c.T[i]
        T_pre = T.copy()
        T_pre[:3, 3] -= pre_m * T[:3, 2]
        pose = Pose.from_matrix(T)  # the pre-grasp: the same rotation (the same quaternion), finite shift
        pre = pose.model_copy(update={"position_m": tuple(float(x) for x in T_pre[:3, 3])})
        grasps.append(Grasp(
            T_base_hand=pose, T_base_pregrasp=pre,
            approach_dir=tuple(float(x) for x in T[:3, 2]), pre_grasp_distance_m=pre_m,
            opening_m=float(res.opening[i]), object_width_m=float(res.width[i]),
            pattern=PATTERN_NAMES[int(c.pattern[i])], candidate=i, axis_s_m=float(c.s[i]),
            backoff_m=float(res.backoff[i]), angle_rad=float(c.angle[i]), face_turn=int(c.turn[i]),
            quality=float(c.quality[i]),
            ik_branch=a.branch, q_rad=tuple(float(x) for x in a.q), q_pregrasp_rad=tuple(float(x) for x in a.q_pre),
            phi_s_rad=a.phi_s, distance_m=a.distance_m))
    counts = {r: 0 for r in REJECTION_REASONS}
    for r in res.rejects:
        counts[r.reason] += 1
    rows = sorted(res.rejects)[:max_records]
    ids = np.array([r.candidate for r in rows], dtype=int)
    pats = np.asarray(PATTERN_NAMES)[c.pattern[ids]].tolist() if rows else []
    records = Rejections(candidate=[r.candidate for r in rows], pattern=pats, reason=[r.reason for r in rows],
                         detail=[r.detail for r in rows], count=[r.count for r in rows],
                         other=[r.other for r in rows], tcp_position_m=c.T[ids, :3, 3].astype(np.float32),
                         approach_dir=c.T[ids, :3, 2].astype(np.float32))
    ok = bool(grasps)
    reason = ""
    if not ok:
        top = ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]) if v)
        reason = f"no grasp on '{req.target_id}': {len(c.pattern)} candidates rejected ({top or 'none generated'})"
    return GraspReply(
        ok=ok, reason=reason, target_id=req.target_id, grasps=grasps, n_candidates=len(c.pattern),
        n_unchecked=res.n_unchecked, rejected={k: v for k, v in counts.items() if v}, rejections=records,
        n_points_used=res.n_points_used, timings=GraspTimings(**res.timings))


def plan_grasps(req: GraspRequest, cfg: GraspConfig) -> GraspReply:
    """Ranked collision-free reachable grasps on the request's target (see the package doc)."""
    t0 = time.perf_counter()
    try:
        tg = _target(req, cfg)
    except BinpickError as exc:
        return _fail(req, str(exc), t0)
    share, wall = in_walls(tg.model, tg.T_base_object, tg.bin, tg.table_z_m)
    if share > cfg.max_in_wall_share:
        return _fail(req, f"no grasp on '{req.target_id}': {share:.0%} of its fitted volume lies inside the bin's "
                     f"{wall} (over {cfg.max_in_wall_share:.0%}): a fit to the wall, not a part", t0)
    o = req.options
    pre_m = cfg.hand.pre_grasp_distance_m if o.pre_grasp_distance_m is None else o.pre_grasp_distance_m

    exhaustive = cfg.reach.exhaustive if o.exhaustive is None else o.exhaustive

    cache: dict = {}  # the scene, built by the first search and shared by the next
    spent: dict[str, float] = {}

    def run(c: GraspConfig, depth: str) -> SearchResult:
        return search(tg, c, tuple(o.patterns) if o.patterns is not None else None, pre_m,
                      o.max_grasps or cfg.reach.max_grasps, o.ranking or cfg.reach.ranking,
                      cfg.reach.check_arm if o.check_arm is None else o.check_arm, exhaustive, depth, cache)

    try:
        for name, c, depth in _passes(cfg, exhaustive):
            answered = name
            res = run(c, depth)
            for k, v in res.timings.items():
                spent[k] = spent.get(k, 0.0) + v
            if res.accepted:
                break
        res = res._replace(timings=spent)  # the stage times of every search run
    except BinpickError as exc:  # e.g. a degenerate fitted pose that passed the message checks
        return _fail(req, f"grasp search failed: {exc}", t0)
    cap = cfg.max_rejection_records if o.max_rejection_records is None else o.max_rejection_records
    rep = reply_from_search(req, res, pre_m, cap)
    return rep.model_copy(update={"search_pass": answered, "timings": rep.timings.model_copy(
        update={"total_s": time.perf_counter() - t0})})


def _passes(cfg: GraspConfig, exhaustive: bool) -> list[tuple[str, GraspConfig, str]]:
    """The searches run in turn until one finds a grasp: (name, config, depth). First the full-depth
    candidates, then their shallow copies (fingertips clear of a wall top or a low neighbour), then both with
    the tight clearance (a target by a wall). An exhaustive search checks both depths in one pass."""
    h = cfg.hand
    shallow = h.shallow_backoff_m > 0 or h.shallow_backoff_flat_m > 0
    out = [("both", cfg, "both") if exhaustive and shallow else ("full", cfg, "full")]
    if shallow and not exhaustive:
        out.append(("shallow", cfg, "shallow"))
    if h.opening == "fit" and h.tight_clearance_m < h.clearance_m:
        out.append(("tight", cfg.model_copy(update={"hand": h.model_copy(
            update={"clearance_m": h.tight_clearance_m})}), "both"))
    return out
