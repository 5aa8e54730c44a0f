"""Mappings of path planning (/scene/path, foxglove.SceneUpdate): the TCP's path along the planned trajectory,
one line strip per segment (to pre-grasp, approach, lift, to place...)."""

from __future__ import annotations

import numpy as np
from foxglove.messages import LinePrimitive

from common.foxglove.build import color, entity, points3, pose
from common.foxglove.build import update as scene_update
from common.foxglove.mapping import FoxContext, fox_mapper
from common.kinematics import tcp_poses
from common.messages.path import PathReply
from common.palette import SEGMENT_COLORS


@fox_mapper("binpick.PathReply")
def path_reply(m: PathReply, ctx: FoxContext):
    if not m.ok or len(m.q_rad) == 0:
        return [("/scene/path", scene_update([], ["tcp"], ctx.stamp_ns))]
    times = np.asarray(m.times_s)
    tcp = tcp_poses(np.asarray(m.q_rad, dtype=float))[:, :3, 3]
    lines = []
    for seg in m.segments:
        sel = (times >= seg.t_start_s - 1e-9) & (times <= seg.t_end_s + 1e-9)
        if sel.sum() >= 2:
            lines.append(LinePrimitive(pose=pose(np.eye(4)), thickness=0.003, points=points3(tcp[sel]),
                                       color=color(SEGMENT_COLORS.get(seg.name, (230, 230, 230)))))
    return [("/scene/path", scene_update([entity("tcp", ctx.stamp_ns, lines=lines)], [], ctx.stamp_ns))]
