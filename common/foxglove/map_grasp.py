"""Mappings of grasp planning (/scene/grasps, foxglove.SceneUpdate): the ranked grasps as arrows along their
approach, every rejected candidate as a stub along its approach coloured by the first check it failed, and the
chosen hand (palm, fingers at the grasp's opening, LRF housing) at the best grasp."""

from __future__ import annotations

import numpy as np
from foxglove.messages import ArrowPrimitive, LinePrimitive, LinePrimitiveLineType

from common.foxglove.build import color, entity, points3, pose, shape_primitives
from common.foxglove.build import update as scene_update
from common.foxglove.mapping import FoxContext, fox_mapper
from common.messages.grasp import GraspReply
from common.palette import HAND_COLOR, REASON_COLORS
from common.robot import HAND_SHAPES, T_FLANGE_TCP, finger_shapes
from common.se3 import inv, rot_y

_ARROW_M = 0.06  # ranked grasps: an arrow this long ending at the TCP
_STUB_M = 0.02  # rejected candidates: a stub this long ending at the TCP
_X_TO_Z = np.eye(4)
_X_TO_Z[:3, :3] = rot_y(-np.pi / 2)  # a Foxglove arrow points along its pose's x; ours along the hand's z


@fox_mapper("binpick.GraspReply")
def grasp_reply(m: GraspReply, ctx: FoxContext):
    ents, gone = [], []
    if m.grasps:
        arrows = []
        for g in m.grasps:
            T = g.T_base_hand.to_matrix()
            start = T.copy()
            start[:3, 3] -= _ARROW_M * T[:3, 2]
            arrows.append(ArrowPrimitive(pose=pose(start @ _X_TO_Z), shaft_length=0.8 * _ARROW_M,
                                         shaft_diameter=0.004, head_length=0.2 * _ARROW_M, head_diameter=0.01,
                                         color=color(REASON_COLORS["ok"])))
        ents.append(entity("ranked", ctx.stamp_ns, arrows=arrows))
        best = m.grasps[0]
        shapes = [s for s in HAND_SHAPES if not s.name.startswith("finger")] + list(finger_shapes(best.opening_m))
        T_flange = best.T_base_hand.to_matrix() @ inv(T_FLANGE_TCP)
        ents.append(entity("chosen_hand", ctx.stamp_ns, **shape_primitives(shapes, T_flange, HAND_COLOR, 0.6)))
    else:
        gone += ["ranked", "chosen_hand"]
    rj = m.rejections
    if len(rj):
        ends = np.asarray(rj.tcp_position_m, dtype=float)
        starts = ends - _STUB_M * np.asarray(rj.approach_dir, dtype=float)
        P = np.stack([starts, ends], axis=1).reshape(-1, 3)  # LineList: a segment per consecutive pair
        colors = [color(REASON_COLORS.get(r, (255, 255, 255))) for r in rj.reason for _ in range(2)]
        ents.append(entity("rejected", ctx.stamp_ns, lines=[LinePrimitive(
            type=LinePrimitiveLineType.LineList, pose=pose(np.eye(4)), thickness=0.0015, points=points3(P),
            colors=colors)]))
    else:
        gone.append("rejected")
    return [("/scene/grasps", scene_update(ents, gone, ctx.stamp_ns))]
