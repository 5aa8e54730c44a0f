"""Warm start (RecognizeRequest.prior): priors are verified like any hypothesis; a vanished one is dropped
and what it covered is searched again."""

import json

import numpy as np

from common.messages.recognition import RecognizeRequest, Scan
from services.recognition.config import RecognitionConfig
from services.recognition.core import recognize
from services.recognition.score import score_scene


def _run(points, origins, models, prior=()):
    req = RecognizeRequest(scans=[Scan(points=points, origins=origins)], model_ids=["cylinder"], models=models,
                           prior=list(prior))
    rep = recognize(req, RecognitionConfig())
    assert rep.ok, rep.reason
    return rep


def _truth(d):
    return list(zip([str(m) for m in d["truth_model"]], d["truth_T"], strict=False))


def test_prior_is_reused_and_a_vanished_one_dropped(scan_set):
    d = np.load(scan_set("paper", 80000, 1))
    models = json.loads(str(d["models"]))
    cold = _run(d["points"], d["origins"], models)
    warm = _run(d["points"], d["origins"], models, cold.detections)
    assert warm.counts.tried < cold.counts.tried
    for rep in (cold, warm):
        s = score_scene([(x.model_id, x.T_base_object.to_matrix()) for x in rep.detections], _truth(d), {})
        assert all(t["found"] for t in s["truths"]) and s["false"] == 0
    # the top object picked: its prior fails, the two below are found again
    T = d["truth_T"]
    top = int(np.argmax(T[:, 2, 3]))
    pts = d["points"].astype(float)
    R, c = T[top, :3, :3], T[top, :3, 3]
    local = (pts - c) @ R
    r, half = float(models["cylinder"]["radius_m"]), float(models["cylinder"]["length_m"]) / 2
    gone = (np.hypot(local[:, 0], local[:, 1]) < r + 0.006) & (np.abs(local[:, 2]) < half + 0.006)
    rep = _run(d["points"][~gone], d["origins"][~gone], models, warm.detections)
    rest = [t for i, t in enumerate(_truth(d)) if i != top]
    s = score_scene([(x.model_id, x.T_base_object.to_matrix()) for x in rep.detections], rest, {})
    assert all(t["found"] for t in s["truths"]) and s["false"] == 0
