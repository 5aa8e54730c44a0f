"""Mappings of the hardware's messages: each scan view as a foxglove.PointCloud (/scan/<view>) and the sensor's
path (/scene/scan), the arm's links as foxglove.FrameTransforms (/tf), the ground truth (/scene/truth) and
the cell a reset loads (/scene/cell: the table, the bin, the drop-off box) as foxglove.SceneUpdate."""

from __future__ import annotations

import numpy as np
from foxglove.messages import CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Quaternion, Vector3

from common.collision.primitives import WALL_NAMES, bin_walls
from common.foxglove.build import (
    BASE_FRAME,
    color,
    entity,
    part_model,
    part_primitives,
    point_cloud,
    points3,
    pose,
    stamp,
    text,
    translation_rotation,
)
from common.foxglove.build import update as scene_update
from common.foxglove.mapping import FoxContext, fox_mapper
from common.foxglove.robot import link_frames
from common.messages.sim import BoxSpec, JointState, ResetRequest, ScanReply, SceneSpec, TableSpec, Truth
from common.palette import HELD_COLOR, TRUTH_COLOR, VIEW_COLORS, WALL_COLOR
from common.se3 import make_T

__all__ = ["TF_TOPIC", "TRUTH_TF_TOPIC"]

TF_TOPIC = "/tf"
TRUTH_TF_TOPIC = "/truth/tf"
"""The true parts' frames (``truth/<name>`` in base_link): Foxglove's 3D panel reads transforms on any topic."""


@fox_mapper("binpick.ScanReply")
def scan_reply(m: ScanReply, ctx: FoxContext):
    out, start = [], 0
    for name, n in zip(m.view_names, m.view_counts, strict=False):
        out.append((f"/scan/{name}", point_cloud(m.points[start:start + n], ctx.stamp_ns)))
        start += n
    if m.T_base_sensor:
        lines, k = [], 0
        for i, n in enumerate(m.line_counts):
            P = np.array([p.position_m for p in m.T_base_sensor[k:k + n]])
            lines.append(LinePrimitive(pose=pose(np.eye(4)), thickness=0.002, points=points3(P),
                                       color=color(VIEW_COLORS[i % len(VIEW_COLORS)])))
            k += n
        out.append(("/scene/scan", scene_update([entity("sensor_path", ctx.stamp_ns, lines=lines)])))
    return out


@fox_mapper("binpick.JointState")
def joint_state(m: JointState, ctx: FoxContext):
    ts = stamp(ctx.stamp_ns)
    tfs = []
    for parent, child, (tx, ty, tz), (w, x, y, z) in link_frames(m.q_rad):
        tfs.append(FrameTransform(timestamp=ts, parent_frame_id=parent, child_frame_id=child,
                                  translation=Vector3(x=tx, y=ty, z=tz), rotation=Quaternion(x=x, y=y, z=z, w=w)))
    return [(TF_TOPIC, FrameTransforms(transforms=tfs))]


@fox_mapper("binpick.Truth")
def truth(m: Truth, ctx: FoxContext):
    """Each part a frame ``truth/<name>`` on /truth/tf, moved by every message; the parts themselves (a mesh
    can be thousands of triangles) on /scene/truth, each in its frame, sent whole, but only when the set of
    parts, their models or the held one changes: a pick's lift and transfer move frames, not triangles."""
    ts = stamp(ctx.stamp_ns)
    tfs = []
    for o in m.objects:
        t, q = translation_rotation(o.T_base_object.to_matrix())
        tfs.append(FrameTransform(timestamp=ts, parent_frame_id=BASE_FRAME, child_frame_id=f"truth/{o.name}",
                                  translation=t, rotation=q))
    out = [(TRUTH_TF_TOPIC, FrameTransforms(transforms=tfs))]
    models = ctx.state.get("models", {})
    key = tuple((o.name, o.model_id, o.name == m.held, o.model_id in models) for o in m.objects)
    if key == ctx.state.get("truth_key"):
        return out
    ctx.state["truth_key"] = key
    ents, shown = [], set()
    for o in m.objects:
        model = part_model(o.model_id, models.get(o.model_id))
        prims = part_primitives(model, np.eye(4), HELD_COLOR if o.name == m.held else TRUTH_COLOR, 0.5)
        ents.append(entity(o.name, ctx.stamp_ns, frame=f"truth/{o.name}", frame_locked=True,
                           texts=[text(np.eye(4), o.name, TRUTH_COLOR)], **prims))
        shown.add(o.name)
    gone = ctx.state.get("truth_names", set()) - shown
    ctx.state["truth_names"] = shown
    return [*out, ("/scene/truth", scene_update(ents, sorted(gone), ctx.stamp_ns))]


def _walls(box: BoxSpec, top_z: float) -> list[CubePrimitive]:
    (cx, cy), (ix, iy) = box.center_xy_m, box.inner_size_xy_m
    names = {WALL_NAMES[w] for w in box.walls}
    return [CubePrimitive(pose=pose(o.T_base_obstacle), size=Vector3(x=2 * o.size[0], y=2 * o.size[1],
                                                                   z=2 * o.size[2]), color=color(WALL_COLOR, 0.6))
            for o in bin_walls((cx, cy, 0.0), ix, iy, box.wall_height_m, box.wall_thickness_m, top_z)
            if o.name in names]


@fox_mapper("binpick.ResetRequest")
def reset_request(m: ResetRequest, ctx: FoxContext):
    # None: the embedded paper scene, whose table and boxes are SceneSpec's defaults (no bin)
    tb = m.scene.table if m.scene else TableSpec()
    boxes = {"bin": m.scene.bin if m.scene else None,
             "dropoff": m.scene.dropoff if m.scene else SceneSpec.model_fields["dropoff"].default}
    (tx, ty), (sx, sy) = tb.center_xy_m, tb.size_xy_m
    table = CubePrimitive(pose=pose(make_T(t=np.array([tx, ty, tb.top_z_m - 0.02]))),
                          size=Vector3(x=sx, y=sy, z=0.04), color=color((190, 190, 185), 0.4))
    ents = [entity("table", ctx.stamp_ns, cubes=[table])]
    ents += [entity(name, ctx.stamp_ns, cubes=_walls(box, tb.top_z_m)) for name, box in boxes.items() if box]
    gone = sorted(name for name, box in boxes.items() if box is None)
    return [("/scene/cell", scene_update(ents, gone, ctx.stamp_ns))]
