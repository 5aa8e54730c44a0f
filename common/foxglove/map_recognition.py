"""Mappings of recognition: the merged cloud it got (/recognition/merged, foxglove.PointCloud) and the fitted
parts, each its primitive or mesh labelled with its error e (/scene/fitted, foxglove.SceneUpdate)."""

from __future__ import annotations

import numpy as np

from common.foxglove.build import entity, part_model, part_primitives, point_cloud, text
from common.foxglove.build import update as scene_update
from common.foxglove.mapping import FoxContext, fox_mapper
from common.messages.recognition import RecognizeReply, RecognizeRequest
from common.palette import FITTED_COLOR


@fox_mapper("binpick.RecognizeRequest")
def recognize_request(m: RecognizeRequest, ctx: FoxContext):
    pts = np.concatenate([s.points for s in m.scans]) if m.scans else np.zeros((0, 3), np.float32)
    ctx.state.setdefault("models", {}).update(m.models)  # the specs the reply's (and the truth's) ids refer to
    return [("/recognition/merged", point_cloud(pts, ctx.stamp_ns))]


@fox_mapper("binpick.RecognizeReply")
def recognize_reply(m: RecognizeReply, ctx: FoxContext):
    ents, models = [], ctx.state.get("models", {})
    for i, d in enumerate(m.detections):
        T = d.T_base_object.to_matrix()
        prims = part_primitives(part_model(d.model_id, models.get(d.model_id)), T, FITTED_COLOR, 0.8)
        ents.append(entity(f"obj{i}", ctx.stamp_ns, texts=[text(T, f"obj{i} {d.model_id} e={d.e_mm:.1f} mm")],
                           **prims))
    before = ctx.state.get("fitted", 0)
    ctx.state["fitted"] = len(ents)
    return [("/scene/fitted", scene_update(ents, [f"obj{i}" for i in range(len(ents), before)], ctx.stamp_ns))]
