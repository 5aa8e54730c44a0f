"""Mappings of path planning: the TCP path of the planned trajectory, by segment."""

from __future__ import annotations

import numpy as np
import rerun as rr

from common.kinematics import tcp_poses
from common.messages.path import PathReply
from common.palette import SEGMENT_COLORS
from common.view.convert import ViewContext, mapper


@mapper("binpick.PathReply")
def path_reply(rec: rr.RecordingStream, m: PathReply, ctx: ViewContext) -> None:
    if not m.ok or len(m.q_rad) == 0:
        rec.log("logs/path", rr.TextLog(f"no path: {m.reason}", level=rr.TextLogLevel.WARN))
        return
    times = np.asarray(m.times_s)
    tcp = tcp_poses(np.asarray(m.q_rad, dtype=float))[:, :3, 3]
    strips, colors, labels = [], [], []
    for seg in m.segments:
        sel = (times >= seg.t_start_s - 1e-9) & (times <= seg.t_end_s + 1e-9)
        if sel.sum() >= 2:
            strips.append(tcp[sel])
            colors.append(SEGMENT_COLORS.get(seg.name, (230, 230, 230)))
            labels.append(f"{seg.name} ({seg.planner})")
    rec.log("world/path/tcp", rr.LineStrips3D(strips, colors=colors, labels=labels, radii=0.003))
    rec.log("timings/path/total", rr.Scalars(m.timings.total_s * 1e3))
    rec.log("logs/path", rr.TextLog(f"planner {m.planner}, branch {m.branch}, phi_s {m.phi_s_rad:.2f} rad, "
                                    f"cost {m.total_cost_rad:.2f} rad, {m.duration_s:.1f} s"))
