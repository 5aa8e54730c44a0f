"""The expensive end of the search for one chunk of candidates: IK (all branches, joint limits, the
pre-grasp on the same branch) and the arm at grasp and pre-grasp.

Within a candidate the branches are tried by ascending phi_s; the first whose arm is free at both the grasp
and the pre-grasp is kept, and the grasp's rank key gets that branch's phi_s.
"""

from __future__ import annotations

import time

import numpy as np

from common.collision.hand_check import target_points
from common.collision.octree import CloudOctree
from services.grasp import reach as rc
from services.grasp.arm import check_arm
from services.grasp.cloud import crop, remove_sparse, voxel_octree
from services.grasp.config import GraspConfig
from services.grasp.obstacles import ObstacleSet, explained
from services.grasp.types import Accepted, Target

__all__ = ["ArmContext", "ik_and_arm"]

_IK_DETAIL = {rc.UNREACHABLE: ("unreachable", "no IK branch reaches the grasp pose"),
              rc.JOINT_LIMIT: ("joint_limit", "every IK branch of the grasp leaves the joint limits"),
              rc.UNREACHABLE_PRE: ("unreachable", "pre-grasp: no branch of the grasp reaches it within the "
                                   "joint limits and the joint jump limit")}


class ArmContext:
    """What the arm check needs for one request; the cloud's octree is built on first use."""

    def __init__(self, tg: Target, obstacles: ObstacleSet, cfg: GraspConfig, check: bool):
        self.tg, self.obstacles, self.cfg, self.check = tg, obstacles, cfg, check
        self._octree: CloudOctree | None = None
        self.ik_s = self.arm_s = 0.0

    def octree(self) -> CloudOctree:
        if self._octree is None:
            r, tg = self.cfg.reach, self.tg
            h = self.cfg.hand
            big = np.full(3, np.inf)
            pts = crop(tg.cloud, np.array([-np.inf, -np.inf, tg.table_z_m + h.cloud.table_band_m]), big)
            pts = pts[~explained(pts, self.obstacles, max(0.0, h.cloud.target_margin_m - h.object_margin_m))]
            pts = pts[remove_sparse(pts, h.cloud.sparse_voxel_m, h.cloud.sparse_min_points)]
            if r.arm_ignore_target and len(pts):
                pts = pts[~target_points(pts, tg.model, tg.T_base_object, self.cfg.hand.cloud.target_margin_m)]
            self._octree = voxel_octree(pts, r.arm_octree_m)
        return self._octree

    def arm(self, q: np.ndarray) -> tuple[np.ndarray, list[str]]:
        if not self.check:
            return np.zeros(len(q), dtype=bool), [""] * len(q)
        r = self.cfg.reach
        return check_arm(q, self.octree(), self.obstacles, self.tg.table_z_m, r.arm_margin_m)


def ik_and_arm(idx: np.ndarray, T: np.ndarray, T_pre: np.ndarray, dist: np.ndarray, key: np.ndarray,
               ctx: ArmContext, need: int, batch: int = 8) -> tuple[list[Accepted], list[tuple[int, str, str]]]:
    """Candidates ``idx`` (n,) with grasp / pre-grasp poses (n, 4, 4), distances (n,) [m] and rank keys
    ``key`` (n, 2) (tie group, tie-break): the accepted grasps and the rejections (candidate, reason,
    detail). The arm is checked ``batch`` candidates at a time in rank order (tie group, least phi_s of any
    branch, tie-break); once ``need`` are accepted and no unchecked candidate can rank above them (its least
    phi_s bounds the phi_s of the branch it would be accepted with), the rest stays unchecked."""
    accepted: list[Accepted] = []
    rejected: list[tuple[int, str, str]] = []
    if len(idx) == 0:
        return accepted, rejected
    t = time.perf_counter()
    rch = rc.reach(T, T_pre, ctx.cfg.reach.max_joint_jump_rad)
    ctx.ik_s += time.perf_counter() - t
    for j in np.flatnonzero(rch.status != rc.OK):
        reason, detail = _IK_DETAIL[int(rch.status[j])]
        rejected.append((int(idx[j]), reason, detail))
    t = time.perf_counter()
    ok = np.flatnonzero(rch.status == rc.OK)
    low = rch.phi[ok, rch.order[ok, 0]]  # least phi_s: a lower bound on the accepted branch's
    ok = ok[np.lexsort((key[ok, 1], low, key[ok, 0]))]
    done: list[tuple[tuple, Accepted]] = []
    for a in range(0, len(ok), batch):
        if len(done) >= need:
            kth = sorted(k for k, _ in done)[need - 1]
            j = ok[a]
            if (key[j, 0], rch.phi[j, rch.order[j, 0]], key[j, 1]) > kth:
                break
        for j, acc, fail in _arm_batch(ok[a:a + batch], rch, ctx):
            if acc is None:
                rejected.append((int(idx[j]), *fail))
            else:
                acc = acc._replace(candidate=int(idx[j]), distance_m=float(dist[j]))
                done.append(((key[j, 0], acc.phi_s, key[j, 1]), acc))
    ctx.arm_s += time.perf_counter() - t
    return [acc for _, acc in done], rejected


def _arm_batch(rows: np.ndarray, rch: rc.Reach, ctx: ArmContext):
    """For candidates ``rows`` of ``rch``: (row, Accepted or None, (reason, detail) or None), trying the
    usable branches by ascending phi_s until the arm is free at grasp and pre-grasp."""
    out = []
    pending = rows.tolist()
    first_fail: dict[int, tuple[str, str]] = {}
    for rank in range(8):
        sel = np.array([j for j in pending if rch.usable[j, rch.order[j, rank]]], dtype=int)
        pending = []
        if len(sel) == 0:
            break
        br = rch.order[sel, rank]
        q, q_pre = rch.q[sel, br], rch.q_pre[sel, br]
        bad, what = ctx.arm(np.concatenate([q, q_pre]))
        n = len(sel)
        for m, j in enumerate(sel.tolist()):
            if not bad[m] and not bad[n + m]:
                out.append((j, Accepted(-1, int(br[m]), q[m], q_pre[m], float(rch.phi[j, br[m]]), 0.0), None))
                continue
            if j not in first_fail:
                first_fail[j] = ("arm_grasp", what[m]) if bad[m] else ("arm_pregrasp", what[n + m])
            if rank + 1 < 8 and np.isfinite(rch.phi[j, rch.order[j, rank + 1]]):
                pending.append(j)
            else:
                reason, detail = first_fail[j]
                out.append((j, None, (reason, f"{detail} (best branch {int(rch.order[j, 0])}; "
                                              f"{int(rch.usable[j].sum())} branches tried)")))
    return out
