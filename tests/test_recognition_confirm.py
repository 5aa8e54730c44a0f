"""Incremental recognition: priors that did not move keep their poses unfitted (confirmed by verification and
their Eq. 2 error), one that moved is fitted again, and new parts are searched for only where told."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.recognition import RecognizeRequest
from common.messages.sim import ResetRequest, ScanRequest
from services.cell.config import CellConfig
from services.cell.session import scans_of, workspace
from services.recognition.config import RecognitionConfig
from services.recognition.core import recognize
from sim.config import SimConfig
from sim.core import SimCore
from sim.scene import random_pile_scene

MODELS = ["cylinder_r30_l150", "pillar_s40_l150"]


@pytest.fixture(scope="module")
def scanned():
    core = SimCore(SimConfig())
    scene = random_pile_scene(6, 11)
    core.reset(ResetRequest(scene=scene))
    lo, hi = workspace(CellConfig(), scene.bin)
    req = RecognizeRequest(scans=scans_of(core.scan(ScanRequest())), model_ids=MODELS, crop_min_m=lo, crop_max_m=hi)
    cold = recognize(req, RecognitionConfig())
    assert cold.ok and len(cold.detections) >= 4, cold.reason
    return req, cold


def _positions(dets):
    return np.array([d.T_base_object.position_m for d in dets])


def test_unmoved_priors_keep_their_poses_and_no_search_runs_outside_the_boxes(scanned):
    req, cold = scanned
    cfg = RecognitionConfig()
    warm = recognize(req.model_copy(update={"prior": cold.detections}), cfg)
    far = ((5.0, 5.0, 0.0), (5.1, 5.1, 0.1))  # nothing there: no new part is looked for
    kept = recognize(req.model_copy(update={"prior": cold.detections, "confirm_prior": True,
                                            "search_boxes_m": [far]}), cfg)
    assert kept.ok and len(kept.detections) == len(cold.detections)
    P, Q = _positions(cold.detections), _positions(kept.detections)
    assert max(np.linalg.norm(Q - p, axis=1).min() for p in P) < 1e-6  # the very poses, unfitted
    assert kept.counts.tried < warm.counts.tried  # no fits of the priors, no seeds


def test_a_prior_that_moved_is_not_kept_where_it_was(scanned):
    req, cold = scanned
    moved = cold.detections[0]
    p = np.asarray(moved.T_base_object.position_m) + np.array([0.0, 0.04, 0.0])
    shifted = moved.model_copy(update={"T_base_object": moved.T_base_object.model_copy(
        update={"position_m": tuple(float(x) for x in p)})})
    rep = recognize(req.model_copy(update={"prior": [shifted, *cold.detections[1:]], "confirm_prior": True}),
                    RecognitionConfig())
    Q = _positions(rep.detections)
    assert np.linalg.norm(Q - p, axis=1).min() > 0.01  # not confirmed at the wrong place
    assert np.linalg.norm(Q - _positions(cold.detections[:1]), axis=1).min() < 0.01  # fitted back onto the part
