"""Mappings of recognition: the merged cloud it got and the fitted models with their error e."""

from __future__ import annotations

import numpy as np
import rerun as rr

from common.messages.recognition import RecognizeReply, RecognizeRequest
from common.view.convert import ViewContext, mapper
from common.view.draw import clear_object, draw_object


@mapper("binpick.RecognizeRequest")
def recognize_request(rec: rr.RecordingStream, m: RecognizeRequest, ctx: ViewContext) -> None:
    pts = np.concatenate([s.points for s in m.scans]) if m.scans else np.zeros((0, 3), np.float32)
    rec.log("world/merged", rr.Points3D(pts, colors=(180, 180, 180), radii=0.001))
    ctx.state.setdefault("models", {}).update(m.models)  # the specs the reply's (and the truth's) ids refer to


@mapper("binpick.RecognizeReply")
def recognize_reply(rec: rr.RecordingStream, m: RecognizeReply, ctx: ViewContext) -> None:
    models, shown = ctx.state.setdefault("models", {}), ctx.state.setdefault("shown", {})
    for i, d in enumerate(m.detections):
        draw_object(rec, f"world/fitted/obj{i}", d.model_id, d.T_base_object.to_matrix(), (60, 200, 255),
                    f"obj{i} {d.model_id} e={d.e_mm:.1f} mm", models.get(d.model_id), shown)
    for i in range(len(m.detections), ctx.state.get("fitted", 0)):  # the last reply's parts this one has not
        clear_object(rec, f"world/fitted/obj{i}", shown)
    ctx.state["fitted"] = len(m.detections)
    t = m.timings
    for name in ("preprocess_s", "hypotheses_s", "coarse_s", "fine_s", "select_s", "total_s"):
        rec.log(f"timings/recognition/{name[:-2]}", rr.Scalars(getattr(t, name) * 1e3))
    rec.log("logs/recognition", rr.TextLog(
        f"{len(m.detections)} detections; hypotheses tried {m.counts.tried}, converged {m.counts.converged}, "
        f"under threshold {m.counts.under_threshold}; e [mm]: {[round(d.e_mm, 1) for d in m.detections]}"))
