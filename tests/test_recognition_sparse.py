"""Acceptance tests that scale with the measured point density: support's coverage radius and the
isolated-voxel filter's radius (sparse scans: found where fixed radii missed them, still no false ones)."""

import json

import numpy as np
import pytest

from common.messages.recognition import RecognizeRequest, Scan
from services.recognition.config import PreprocessConfig, RecognitionConfig, SearchConfig
from services.recognition.core import recognize
from services.recognition.nn import Index
from services.recognition.score import score_scene
from services.recognition.verify import coverage_radius

FIXED = RecognitionConfig(preprocess=PreprocessConfig(outlier_spacing_factor=0),
                          search=SearchConfig(support_spacing_factor=0))


def _plane(n: int, side_m: float, seed: int) -> np.ndarray:
    xy = np.random.default_rng(seed).uniform(0, side_m, (n, 2))
    return np.column_stack([xy, np.zeros(n)])


def test_coverage_radius_is_the_inlier_distance_when_dense_and_grows_with_the_spacing():
    g = np.arange(0, 0.1, 0.004)
    grid = np.array([[x, y, 0.0] for x in g for y in g])  # the search cloud's 4 mm voxels
    assert coverage_radius(grid, Index(grid), 0.006, 1.5) == pytest.approx(0.006, abs=1e-9)  # 1.5 x 4 mm
    assert coverage_radius(grid, Index(grid), 0.006, 0.0) == 0.006
    sparse = _plane(160, 0.1, 0)  # 1 / sqrt(density) = 7.9 mm
    r = coverage_radius(sparse, Index(sparse), 0.006, 1.5)
    assert 1.5 * 0.006 < r < 1.5 * 0.009
    assert coverage_radius(sparse[:3], Index(sparse), 0.006, 1.5) == 0.006  # too few points: no estimate


def _found_false(points, origins, models, truth, cfg):
    req = RecognizeRequest(scans=[Scan(points=points, origins=origins)], model_ids=sorted(models), models=models)
    rep = recognize(req, cfg)
    s = score_scene([(x.model_id, x.T_base_object.to_matrix()) for x in rep.detections], truth, {})
    return sum(t["found"] for t in s["truths"]), s["false"]


def test_sparse_pile_is_found_where_fixed_radii_missed_it(scan_set):
    d = np.load(scan_set("paper", 80000, 1))
    models = json.loads(str(d["models"]))
    truth = list(zip([str(m) for m in d["truth_model"]], d["truth_T"], strict=True))
    i = np.sort(np.random.default_rng(0).choice(len(d["points"]), 1000, replace=False))  # 1/9 of the scan
    assert _found_false(d["points"][i], d["origins"][i], models, truth, FIXED)[0] <= 1
    assert _found_false(d["points"][i], d["origins"][i], models, truth, RecognitionConfig()) == (3, 0)


def test_sparse_random_clutter_makes_no_detection():
    rng = np.random.default_rng(5)
    models = {"cylinder": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15},
              "pillar": {"shape": "square_pillar", "side_m": 0.04, "length_m": 0.15}}
    blobs = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.12], (12, 3))  # sparse lumps and loose points
    pts = np.vstack([rng.uniform(-0.25, 0.25, (600, 3)) * [1, 1, 0.3] + [0, 0, 0.075],
                     *(b + rng.normal(0, 0.02, (80, 3)) for b in blobs)])
    eyes = np.array([[0.6, 0, 0.6], [-0.6, 0, 0.6], [0, 0.6, 0.6], [0, -0.6, 0.6]])
    org = eyes[rng.integers(4, size=len(pts))]
    assert _found_false(pts, org, models, [], RecognitionConfig()) == (0, 0)
