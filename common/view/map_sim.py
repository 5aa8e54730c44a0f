"""Mappings of the hardware's messages: scans per viewpoint, the arm moving, the ground truth."""

from __future__ import annotations

import numpy as np
import rerun as rr

from common.messages.sim import JointState, ScanReply, Truth
from common.palette import VIEW_COLORS
from common.view.convert import ViewContext, mapper
from common.view.draw import arm_link_poses, clear_object, draw_object, log_robot_geometry, rr_quat


@mapper("binpick.ScanReply")
def scan_reply(rec: rr.RecordingStream, m: ScanReply, ctx: ViewContext) -> None:
    start = 0
    for i, (name, n) in enumerate(zip(m.view_names, m.view_counts, strict=False)):
        pts = m.points[start:start + n]
        rec.log(f"world/scan/{name}", rr.Points3D(pts, colors=VIEW_COLORS[i % len(VIEW_COLORS)], radii=0.0015))
        start += n
    if m.T_base_sensor:
        k = 0
        strips = []
        for n in m.line_counts:
            strips.append([p.position_m for p in m.T_base_sensor[k:k + n]])
            k += n
        rec.log("world/scan/sensor_path", rr.LineStrips3D(strips, colors=[(255, 255, 255)], radii=0.002))
    ctx.state["scene_cloud"] = m.points


@mapper("binpick.JointState")
def joint_state(rec: rr.RecordingStream, m: JointState, ctx: ViewContext) -> None:
    if not ctx.state.get("robot_logged"):
        log_robot_geometry(rec)
        ctx.state["robot_logged"] = True
    for link, T in arm_link_poses(np.asarray(m.q_rad)).items():
        rec.log(f"world/robot/{link}", rr.Transform3D(translation=T[:3, 3], quaternion=rr_quat(T[:3, :3])))
    rec.log("status/gripper_opening_mm", rr.Scalars(m.gripper_opening_m * 1e3))


@mapper("binpick.Truth")
def truth(rec: rr.RecordingStream, m: Truth, ctx: ViewContext) -> None:
    seen = set()
    models, shown = ctx.state.setdefault("models", {}), ctx.state.setdefault("shown", {})
    for o in m.objects:
        color = (255, 215, 0) if o.name == m.held else (200, 200, 200)
        draw_object(rec, f"world/truth/{o.name}", o.model_id, o.T_base_object.to_matrix(), color, o.name,
                    models.get(o.model_id), shown)
        seen.add(o.name)
    for gone in ctx.state.get("truth_names", set()) - seen:
        clear_object(rec, f"world/truth/{gone}", shown)
    ctx.state["truth_names"] = seen
