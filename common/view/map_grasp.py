"""Mappings of grasp planning: the ranked grasps, the chosen hand, the candidates by rejection reason."""

from __future__ import annotations

import numpy as np
import rerun as rr

from common.messages.grasp import GraspReply
from common.palette import REASON_COLORS
from common.view.convert import ViewContext, mapper
from common.view.draw import clear_hand, draw_hand


@mapper("binpick.GraspReply")
def grasp_reply(rec: rr.RecordingStream, m: GraspReply, ctx: ViewContext) -> None:
    # entities are overwritten, not cleared first: a Clear and a transform at the same instant lose the transform
    if not m.grasps:
        rec.log("world/grasp/ranked", rr.Clear(recursive=False))
        clear_hand(rec, "world/grasp/chosen_hand")
    if m.grasps:
        T = np.array([g.T_base_hand.to_matrix() for g in m.grasps])
        origins = T[:, :3, 3] - 0.06 * T[:, :3, 2]
        rec.log("world/grasp/ranked", rr.Arrows3D(origins=origins, vectors=0.06 * T[:, :3, 2],
                                                  colors=REASON_COLORS["ok"],
                                                  labels=[f"#{i} {g.pattern}" for i, g in enumerate(m.grasps)]))
        best = m.grasps[0]
        draw_hand(rec, "world/grasp/chosen_hand", best.T_base_hand.to_matrix(), (40, 200, 60), best.opening_m)
    rj = m.rejections
    if not len(rj):
        rec.log("world/grasp/rejected", rr.Clear(recursive=False))
    else:
        # each rejected candidate at its TCP, coloured by the first check it failed, a short stub along Z_E
        colors = [REASON_COLORS.get(r, (255, 255, 255)) for r in rj.reason]
        rec.log("world/grasp/rejected", rr.Arrows3D(origins=rj.tcp_position_m - 0.02 * rj.approach_dir,
                                                    vectors=0.02 * rj.approach_dir, colors=colors,
                                                    labels=[f"{r} {d}" for r, d in zip(rj.reason, rj.detail,
                                                                                       strict=True)]))
    counts = ", ".join(f"{k} {v}" for k, v in sorted(m.rejected.items(), key=lambda kv: -kv[1]))
    rec.log("logs/grasp", rr.TextLog(f"{m.target_id}: {len(m.grasps)} grasps of {m.n_candidates} candidates; "
                                     f"rejected: {counts or 'none'}" + ("" if m.ok else f"; {m.reason}"),
                                     level=rr.TextLogLevel.INFO if m.ok else rr.TextLogLevel.WARN))
    rec.log("timings/grasp/total", rr.Scalars(m.timings.total_s * 1e3))
    if m.ok:
        ctx.mark(f"grasp_{m.target_id}")
