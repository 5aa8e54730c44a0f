"""The search on one target. All candidates (the five patterns along the grasp axis; for a mesh part its
grasp set, and the patterns only along a declared axis) get the cheap checks at once (too wide; on a mesh
part: no grip, a finger where the part is; the table); the survivors then go in rank order, a chunk at a time,
through the hand vs the cloud at the grasp (Fig. 9), the swept approach vs the cloud, the hand and the
approach vs the fitted objects and bin walls (fcl), IK with the joint limits, and the arm at grasp and
pre-grasp, stopping once enough grasps are found.

With ``closest`` ranking the chunks end on distance-bin boundaries, so every candidate ranked above the last
returned grasp has been checked: the list is exactly the best ``max_grasps``. Lengths [m], times [s].

``plan_grasps`` runs the search in stages until one finds a grasp (``core._passes``): the full-depth
candidates (about 800 for a cylinder, 1,200 for a square pillar), then their shallow copies, then both with
the tight finger clearance; the stages share the scene (the cloud near the target, its octree, the fitted
obstacles), built once.
"""

from __future__ import annotations

import time
from itertools import repeat
from typing import NamedTuple

import numpy as np

from common.collision.hand_cloud import hand_point_indices
from common.messages.grasp import PATTERN_NAMES
from common.parts import SquarePillarModel
from common.robot import GRIPPER
from services.grasp.antipodal import grasp_set
from services.grasp.candidates import IN_PART, NO_GRIP, grip_geometry, is_mesh
from services.grasp.checks import hand_at, part_corners, swept_hand, table_clearance
from services.grasp.cloud import CloudChecker, crop, target_distance
from services.grasp.config import GraspConfig
from services.grasp.frames import axis_frame
from services.grasp.hand_obstacles import PASSES, hand_obstacle_hits
from services.grasp.obstacles import FIRST_HIT_NONE, ObstacleSet, build_obstacles
from services.grasp.patterns import Candidates, generate, grasp_set_candidates
from services.grasp.rank import rank_candidates
from services.grasp.select import ArmContext, ik_and_arm
from services.grasp.types import Accepted, Reject, SearchResult, Target

__all__ = ["search"]


def _near_axis(cloud: np.ndarray, origin: np.ndarray, d: np.ndarray, half: float, radius: float) -> np.ndarray:
    """The points within ``radius`` [m] of the axis segment ``origin`` +- ``half`` ``d``: the hand's reach
    from any TCP on the axis."""
    rel = cloud - origin
    off_axis = rel - np.outer(np.clip(rel @ d, -half, half), d)
    return cloud[np.einsum("ij,ij->i", off_axis, off_axis) <= radius * radius]


def _back_off(cands: Candidates, table_z_m: float, h, shallow_m: float, depth: str, limit_m: float) -> tuple[
        Candidates, np.ndarray, np.ndarray, np.ndarray]:
    """Lift TCPs whose fingertips would come within the table margin, by up to ``limit_m`` along -Z_E.
    ``depth`` 'full': those; 'shallow': only their shallow copies (backed off ``shallow_m``, of those backed
    off less); 'both': the two, the copies appended. (candidates, shift [m], is a shallow copy, and the TCP
    position (N, 3) each ranks by: a copy ranks at its full-depth original's distance)."""
    zmin, _ = table_clearance(cands.T, hand_at(GRIPPER.max_opening, h.cloud.include_lrf, h.cloud.cloud_margin_m))
    need = table_z_m + h.table_margin_m - zmin
    down = -cands.T[:, 2, 2]  # how much backing off along -Z_E raises the hand, per metre
    shift = np.where((need > 0) & (down > 1e-3), need / np.maximum(down, 1e-3), 0.0)
    shift = np.where(shift <= limit_m, shift, 0.0)  # beyond the limit: left for the table check
    rank_p = cands.T[:, :3, 3] - shift[:, None] * cands.T[:, :3, 2]
    extra = np.flatnonzero(shift < shallow_m - 1e-9) if shallow_m > 0 and depth != "full" else np.zeros(0, int)
    full = np.arange(len(shift)) if depth != "shallow" else np.zeros(0, int)
    pick = np.concatenate([full, extra])  # shallower copies: fingertips clear of a wall top or a neighbour
    cands = Candidates(*(a[pick] for a in cands))
    shift = np.concatenate([shift[full], np.full(len(extra), shallow_m)])
    T = cands.T.copy()
    T[:, :3, 3] -= shift[:, None] * T[:, :3, 2]
    return cands._replace(T=T), shift, np.arange(len(pick)) >= len(full), rank_p[pick]


class _Scene(NamedTuple):
    """What the checks of one target test against: the cloud near it, the obstacles, the arm context."""

    n_points: int
    checker: CloudChecker
    obstacles: ObstacleSet
    target_obs: ObstacleSet
    ctx: ArmContext


def _prepare(tg: Target, cfg: GraspConfig, frame, pre_m: float, check_arm: bool) -> _Scene:
    """The cloud the hand checks see (within the hand's reach of the grasp axis, not the table's, not what
    a fitted object explains) and the exact obstacles."""
    h = cfg.hand
    reach_m = float(np.linalg.norm(part_corners(swept_hand(hand_at(GRIPPER.max_opening, h.cloud.include_lrf,
                                                                   h.cloud.cloud_margin_m), pre_m)), axis=2).max())
    span = max(abs(frame.span[0]), abs(frame.span[1]))
    rad = span + reach_m + h.max_backoff_m + h.neighbourhood_m
    if is_mesh(tg.model):  # a grasp of its grasp set may sit anywhere on the part, off the axis
        rad += tg.model.bounding_radius_m + max(0.0, h.max_backoff_mesh_m - h.max_backoff_m)
    lo, hi = frame.origin - rad, frame.origin + rad
    lo[2] = max(lo[2], tg.table_z_m + h.cloud.table_band_m)  # the table's points: the table is checked exactly
    near = _near_axis(crop(tg.cloud, lo, hi), frame.origin, frame.direction, span, rad - span)
    obstacles = build_obstacles(tg.others, tg.bin, tg.table_z_m, h.object_margin_m)
    target_obs = build_obstacles([(tg.object_id, tg.model, tg.T_base_object)], None, tg.table_z_m,
                                 h.object_margin_m)
    # what the fitted target and obstacles explain is left to their own (exact) checks: the policy the
    # path planner applies to the approach too (common.collision.hand_cloud)
    bare = build_obstacles(tg.others, tg.bin, tg.table_z_m, 0.0)
    pol = h.cloud_policy()
    near = near[hand_point_indices(near, (tg.model, tg.T_base_object), bare.kinds, bare.sizes, bare.T_base,
                                   tg.table_z_m, pol, target_distance(near, tg.model, tg.T_base_object,
                                                                      pol.target_margin_m), bare.pieces)]
    return _Scene(len(near), CloudChecker(near, h.cloud_octree_m), obstacles, target_obs,
                  ArmContext(tg, obstacles, cfg, check_arm))


def _rejects(ids: list[int], reason: str, details: list[str]) -> list[Reject]:
    """Rejections of candidates ``ids`` for one reason, a detail each (built in C: thousands per request)."""
    return list(map(Reject._make, zip(ids, repeat(reason), details, repeat(0), repeat(""), strict=False)))


def _candidates(tg: Target, cfg: GraspConfig, patterns, depth: str, cache: dict | None):
    """Fig. 6 and Fig. 8: the grasp axis frame and the five patterns' candidates along it (a mesh part:
    along its declared axis only), and a mesh part's grasp set ('antipodal'), backed off where the
    fingertips would meet the table (and the shallow copies ``depth`` asks for)."""
    h = cfg.hand
    made = cache.get("candidates") if cache is not None else None
    if made is None:  # the frame and the candidates depend on neither the depth nor the clearance
        frame = axis_frame(tg.model, tg.T_base_object, np.asarray(cfg.reference_point_m))
        cands = generate(frame, cfg.patterns, patterns)
        if is_mesh(tg.model):
            parts = [cands] if tg.model.axis is not None else []
            if patterns is None or "antipodal" in patterns:
                parts.append(grasp_set_candidates(frame, tg.T_base_object, grasp_set(tg.model, cfg.antipodal)))
            cands = Candidates.concat(parts) if parts else Candidates(*(a[:0] for a in cands))
        made = frame, cands
        if cache is not None:
            cache["candidates"] = made
    # the flat-sided pillar's deeper copies; a mesh part's contacts lie on its TCP's line, 20 mm from the
    # fingertips: 15 mm back keeps them under the pads
    shallow_m = h.shallow_backoff_flat_m if isinstance(tg.model, SquarePillarModel) else h.shallow_backoff_m
    limit = h.max_backoff_mesh_m if is_mesh(tg.model) else h.max_backoff_m
    return (made[0], *_back_off(made[1], tg.table_z_m, h, shallow_m, depth, limit))


def _cheap_checks(tg: Target, h, T: np.ndarray, grip, pre_m: float, rejects: list[Reject]) -> np.ndarray:
    """All candidates at once: too wide for the hand, or the hand (at the grasp or on its approach) too low
    over the table. The survivors' mask."""
    tw = np.flatnonzero(grip.too_wide)
    under = f"{h.min_clearance_m * 1e3:.0f} mm each side of the fingers, or too oblique"
    rejects += _rejects(tw.tolist(), "too_wide", [f"width {w * 1e3:.0f} mm: under {under}"
                                                  for w in grip.width[tw].tolist()])
    alive = ~grip.too_wide
    if grip.refused is not None:  # a mesh part: measured on its mesh (``candidates``)
        for code, reason in ((NO_GRIP, "no_grip"), (IN_PART, "hand_target")):
            ids = np.flatnonzero(alive & (grip.refused == code))
            rejects += _rejects(ids.tolist(), reason, [grip.detail[i] for i in ids.tolist()])
            alive[ids] = False
    for op in np.unique(grip.opening[alive]):
        grp = np.flatnonzero(alive & (grip.opening == op))
        hand = hand_at(float(op), h.cloud.include_lrf, h.cloud.cloud_margin_m)
        zmin, part = table_clearance(T[grp], swept_hand(hand, pre_m))
        low = zmin < tg.table_z_m + h.table_margin_m
        z_mm = np.round((zmin[low] - tg.table_z_m) * 1e3).astype(int).tolist()
        rejects += _rejects(grp[low].tolist(), "table", [
            f"{hand.names[p]} comes to {z} mm above the table (grasp or approach)"
            for z, p in zip(z_mm, part[low].tolist(), strict=True)])
        alive[grp[low]] = False
    return alive


def search(tg: Target, cfg: GraspConfig, patterns: tuple[str, ...] | None, pre_m: float, max_grasps: int,
           ranking: str, check_arm: bool, exhaustive: bool, depth: str = "both",
           cache: dict | None = None) -> SearchResult:
    """Run the search (see the module doc) for one target; ``depth`` picks the full-depth candidates, their
    shallow copies, or both (the copies rank after every full-depth candidate). Searches on one target
    that differ only in ``depth`` or the finger clearance may share a ``cache`` (the scene they check
    against is built once)."""
    h = cfg.hand
    clock = {"candidates_s": 0.0, "hand_s": 0.0, "obstacles_s": 0.0}
    t0 = time.perf_counter()
    # 1. the candidates of the five patterns along the grasp axis, and the cheap checks on all of them
    frame, cands, backoff, shallow, rank_p = _candidates(tg, cfg, patterns, depth, cache)
    anti = cands.pattern == PATTERN_NAMES.index("antipodal")
    grip = grip_geometry(tg.model, tg.T_base_object, cands.T, h, cfg.antipodal,
                         np.where(anti & (backoff == 0), cands.width, np.nan))
    T = cands.T
    rejects: list[Reject] = []
    alive = _cheap_checks(tg, h, T, grip, pre_m, rejects)
    t1 = time.perf_counter()
    clock["candidates_s"] = t1 - t0
    # 2. the scene the hand is checked against (shared by the searches on this target)
    sc = cache.get("scene") if cache is not None else None
    if sc is None:
        sc = _prepare(tg, cfg, frame, pre_m, check_arm)
        if cache is not None:
            cache["scene"] = sc
    ctx = sc.ctx
    ik0, arm0 = ctx.ik_s, ctx.arm_s
    T_pre = T.copy()
    T_pre[:, :3, 3] -= pre_m * T[:, :3, 2]
    # 3. in rank order, a chunk at a time until enough are found: the hand model vs the cloud at the grasp
    # (Fig. 9) and along the approach, vs the fitted objects and walls, then IK (phi_s, Eq. 3) and the arm
    by_rank = ranking == "closest" and not exhaustive
    rk = rank_candidates(cands, alive, shallow, rank_p, cfg.reach, by_rank)
    budget = [h.max_exact_counts]
    clock["hand_s"] += time.perf_counter() - t1
    accepted: list[Accepted] = []
    for ch in rk.chunks:
        if by_rank and len(accepted) >= max_grasps:
            break
        t = time.perf_counter()
        ch = _cloud_stage(ch, T, grip.opening, sc.checker, h, 0.0, "hand_cloud", rejects, budget)
        ch = _cloud_stage(ch, T, grip.opening, sc.checker, h, pre_m, "approach", rejects, budget)
        t2 = time.perf_counter()
        ch = _obstacle_stage(ch, T, grip.opening, sc.obstacles, sc.target_obs, h.cloud.include_lrf, pre_m, rejects)
        t3 = time.perf_counter()
        clock["hand_s"] += t2 - t
        clock["obstacles_s"] += t3 - t2
        key = np.column_stack([rk.group[ch], rk.tie[ch]]) if ranking != "phi_s" else np.column_stack(
            [np.zeros(len(ch)), rk.dist[ch]])
        need = len(ch) + 1 if exhaustive else max_grasps - len(accepted)
        acc, rej = ik_and_arm(ch, T[ch], T_pre[ch], rk.dist[ch], key, ctx, need)
        accepted += acc
        rejects += [Reject(i, reason, detail) for i, reason, detail in rej]
    # 4. the best first
    if ranking == "phi_s":
        accepted.sort(key=lambda a: (a.phi_s, a.distance_m, rk.tie[a.candidate]))
    else:
        accepted.sort(key=lambda a: (rk.group[a.candidate], a.phi_s, rk.tie[a.candidate]))
    chosen = accepted[:max_grasps]
    clock.update(ik_s=ctx.ik_s - ik0, arm_s=ctx.arm_s - arm0, total_s=time.perf_counter() - t0)
    n_unchecked = len(cands.pattern) - len(rejects) - len(chosen)
    return SearchResult(cands, backoff, grip.width, grip.opening, chosen, rejects, n_unchecked, sc.n_points,
                        clock)


def _cloud_stage(ch: np.ndarray, T: np.ndarray, opening: np.ndarray, checker: CloudChecker, h, pre_m: float,
                 reason: str, rejects: list[Reject], budget: list[int]) -> np.ndarray:
    """The hand (``pre_m`` > 0: its swept approach) vs the cloud for candidates ``ch``; the survivors."""
    if checker.exact and len(checker.points) == 0:
        return ch  # nothing left to the cloud checks (often: the fitted objects explain the scene)
    keep = np.ones(len(ch), dtype=bool)
    for op in np.unique(opening[ch]):
        sel = np.flatnonzero(opening[ch] == op)
        hand = swept_hand(hand_at(float(op), h.cloud.include_lrf, h.cloud.cloud_margin_m), pre_m)
        hits = checker.hits(T[ch[sel]], hand)
        bad = sel[hits.bad]
        if hits.counts is not None:  # exact already, for every pose
            n_exact, counts = len(bad), hits.counts[hits.bad]
        else:
            n_exact = min(len(bad), budget[0])
            budget[0] -= n_exact
            counts = checker.exact_counts(T[ch[bad[:n_exact]]], hand)
        prefix = "swept " if pre_m > 0 else ""
        for m, j in enumerate(bad.tolist()):
            if m < n_exact:
                total = int(counts[m].sum())
                if total == 0:
                    continue  # the octree's voxel inflation: exactly clear, re-admitted
                k = int(counts[m].argmax())
                detail = f"{prefix}{hand.names[k]}: {total} cloud points inside the hand"
            else:
                total = 0
                detail = f"{prefix}{hand.names[hits.part[hits.bad][m]]} touches the cloud octree"
            rejects.append(Reject(int(ch[j]), reason, detail, total))
            keep[j] = False
    return ch[keep]


def _obstacle_stage(ch: np.ndarray, T: np.ndarray, opening: np.ndarray, obstacles, target, include_lrf: bool,
                    pre_m: float, rejects: list[Reject]) -> np.ndarray:
    """The hand vs the other fitted objects and the bin walls (with the region between the fingers: another
    object there would be grasped too) and vs the target itself (its parts only: the target belongs between
    the fingers), at the grasp, then along the swept approach (``hand_obstacles``); the survivors."""
    hits = hand_obstacle_hits(T[ch], opening[ch], obstacles, target, include_lrf, pre_m)
    bad = np.flatnonzero(hits.check != FIRST_HIT_NONE)
    for j, c, m in zip(bad.tolist(), hits.check[bad].tolist(), hits.obstacle[bad].tolist(), strict=True):
        swept, tgt, _ = PASSES[c]
        obs = target if tgt else obstacles
        name = obs.names[m]
        if swept:
            reason = "approach"
        else:
            reason = "hand_target" if tgt else "bin_wall" if obs.is_wall[m] else "hand_object"
        rejects.append(Reject(int(ch[j]), reason, f"{'swept ' if swept else ''}{hits.shape[j]} hits {name}", 0,
                              name))
    return ch[hits.check == FIRST_HIT_NONE]
