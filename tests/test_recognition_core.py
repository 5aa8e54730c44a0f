"""The recognition core on simulated bench scenes (the paper's pile at 1 mm noise; clutter with bin walls and
outliers), bad input, and the service over the in-memory bus."""

import json

import numpy as np
import pytest

from common.bus_memory import MemoryBus
from common.messages.recognition import RecognizeReply, RecognizeRequest, Scan
from services.recognition.config import PreprocessConfig, RecognitionConfig
from services.recognition.core import recognize
from services.recognition.score import score_scene
from services.recognition.service import KEY, register


@pytest.fixture
def paper(scan_set):
    """(arrays, models) of the paper's pile, 1 mm range noise."""
    d = np.load(scan_set("paper", 80000, 1))
    return d, json.loads(str(d["models"]))


def _request(points, origins, model_ids=("cylinder",), **kw):
    return RecognizeRequest(scans=[Scan(points=points, origins=origins)], model_ids=list(model_ids), **kw)


def test_known_poses_recovered_upper_first(paper):
    d, models = paper
    rep = recognize(_request(d["points"], d["origins"], models=models), RecognitionConfig())
    assert rep.ok, rep.reason
    dets = [(x.model_id, x.T_base_object.to_matrix()) for x in rep.detections]
    s = score_scene(dets, list(zip([str(m) for m in d["truth_model"]], d["truth_T"], strict=False)), {})
    assert all(t["found"] for t in s["truths"]) and s["false"] == 0
    assert all(t["t_mm"] < 2 and t["axis_deg"] < 2 for t in s["truths"])
    assert s["top_first"]
    assert all(0 < x.e_mm < 10 and x.n_model_points > 0 for x in rep.detections)
    assert rep.counts.tried >= rep.counts.converged >= rep.counts.under_threshold > 0
    assert rep.timings.total_s > 0


def test_deterministic_given_seed(paper):
    d, models = paper
    req = _request(d["points"], d["origins"], models=models, seed=3)
    a, b = recognize(req, RecognitionConfig()), recognize(req, RecognitionConfig())
    assert [x.T_base_object for x in a.detections] == [x.T_base_object for x in b.detections]


@pytest.mark.parametrize("case", ["empty", "nan", "inf", "unknown", "oversize", "mismatch"])
def test_bad_input_is_ok_false_with_reason(case):
    pts = np.random.default_rng(0).uniform(-0.1, 0.1, (500, 3)).astype(np.float32)
    org = np.tile(np.float32([0, 0, 0.6]), (500, 1))
    cfg = RecognitionConfig()
    ids = ["cylinder_r30_l150"]
    if case == "empty":
        pts, org = pts[:0], org[:0]
    elif case == "nan":
        pts = pts.copy()
        pts[7, 1] = np.nan
    elif case == "inf":
        org = org.copy()
        org[3, 0] = np.inf
    elif case == "unknown":
        ids = ["no_such_model"]
    elif case == "oversize":
        cfg = RecognitionConfig(preprocess=PreprocessConfig(max_points=100))
    elif case == "mismatch":
        org = org[:10]
    if case in ("nan", "inf"):  # the schema refuses them; the core still checks what skips the schema
        with pytest.raises(ValueError, match="non-finite"):
            _request(pts, org, ids)
        req = RecognizeRequest.model_construct(scans=[Scan.model_construct(points=pts, origins=org)],
                                               model_ids=ids)
    else:
        req = _request(pts, org, ids)
    rep = recognize(req, cfg)
    assert not rep.ok
    words = {"empty": "empty", "nan": "NaN", "inf": "infinite", "unknown": "no_such_model",
             "oversize": "limit", "mismatch": "origins"}
    assert words[case] in rep.reason


def test_service_on_memory_bus_keeps_serving(paper):
    d, models = paper
    with MemoryBus() as bus:
        register(bus, RecognitionConfig())
        bad = bus.call(KEY, _request(d["points"][:0], d["origins"][:0], models=models), RecognizeReply, 10)
        assert not bad.ok and bad.reason
        req = _request(d["points"], d["origins"], models=models)
        good = bus.call(KEY, req, RecognizeReply, 30)
        assert good.ok and good.request_id == req.request_id and len(good.detections) == 3


def test_clutter_scene_walls_and_outliers_make_no_false_detections(scan_set):
    d = np.load(scan_set("clutter", 90002, 2, walls="keep"))  # the bin walls' points kept: ~85 % of the cloud
    models = json.loads(str(d["models"]))
    rep = recognize(_request(d["points"], d["origins"], sorted(models), models=models), RecognitionConfig())
    dets = [(x.model_id, x.T_base_object.to_matrix()) for x in rep.detections]
    shapes = {k: v["shape"] for k, v in models.items()}
    s = score_scene(dets, list(zip([str(m) for m in d["truth_model"]], d["truth_T"], strict=True)), shapes)
    assert s["false"] == 0 and all(t["found"] for t in s["truths"])


def test_paper_mode_reports_its_counts(paper):
    d, models = paper
    rep = recognize(_request(d["points"], d["origins"], models=models, mode="paper"), RecognitionConfig())
    assert rep.ok and rep.mode == "paper"
    assert rep.counts.tried == RecognitionConfig().search.paper_starts
    assert rep.counts.tried >= rep.counts.converged >= rep.counts.under_threshold > 0
    assert all(x.e_mm < 10 for x in rep.detections)
    top = d["truth_T"][int(np.argmax(d["truth_T"][:, 2, 3]))]
    assert np.linalg.norm(rep.detections[0].T_base_object.to_matrix()[:3, 3] - top[:3, 3]) < 0.01
