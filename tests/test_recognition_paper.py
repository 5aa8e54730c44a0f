"""The paper mode's fits (every start where it ended, for Fig. 14) and its seeding from axis seeds, on the
paper's experiment scene scanned by the simulated LRF from the cell's four views."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.recognition import RecognizeRequest
from common.messages.sim import ResetRequest, ScanRequest
from services.cell.config import CellConfig
from services.cell.session import scans_of, workspace
from services.recognition.config import RecognitionConfig
from services.recognition.core import recognize
from services.recognition.score import axis_error_deg
from sim.core import SimCore
from sim.scene import CYLINDER, paper_experiment_scene


@pytest.fixture(scope="module")
def scanned():
    core = SimCore()
    reset = core.reset(ResetRequest(scene=paper_experiment_scene()))
    scan = core.scan(ScanRequest(viewpoints=CellConfig().viewpoints))
    assert reset.ok and scan.ok
    lo, hi = workspace(CellConfig(), None)
    truth = [o.T_base_object.to_matrix() for o in reset.objects]
    return RecognizeRequest(scans=scans_of(scan), model_ids=[CYLINDER], crop_min_m=lo, crop_max_m=hi,
                            mode="paper"), truth


def _on_an_object(T: np.ndarray, truth: list[np.ndarray]) -> bool:
    return any(np.linalg.norm(T[:3, 3] - t[:3, 3]) < 0.02 and axis_error_deg(T, t) < 20 for t in truth)


def test_paper_mode_reports_every_start_when_asked(scanned):
    req, _ = scanned
    cfg = RecognitionConfig()
    rep = recognize(req.model_copy(update={"report_fits": True}), cfg)
    assert rep.ok, rep.reason
    fits = rep.fits
    assert rep.counts.tried == cfg.search.paper_starts and 0 < len(fits) <= rep.counts.tried
    assert sum(f.converged for f in fits) == rep.counts.converged
    assert sum(f.under_threshold for f in fits) == rep.counts.under_threshold > 0
    assert all(f.under_threshold == (f.converged and f.e_mm < cfg.search.e_threshold_mm) for f in fits)
    assert all(np.isfinite(f.e_mm) and f.n_model_points > 0 and f.model_id == CYLINDER for f in fits)
    # the detections are the best of those fits: the same poses and counts without report_fits
    plain = recognize(req, cfg)
    assert plain.fits == [] and plain.counts == rep.counts
    assert [d.T_base_object for d in plain.detections] == [d.T_base_object for d in rep.detections]


def test_axis_seeding_puts_the_papers_icp_on_the_objects(scanned):
    req, truth = scanned
    cfg = RecognitionConfig()
    share = {}
    for seeding in ("random", "axis"):
        rep = recognize(req.model_copy(update={"report_fits": True, "paper_seeding": seeding}), cfg)
        conv = [f for f in rep.fits if f.converged]
        share[seeding] = np.mean([_on_an_object(f.T_base_object.to_matrix(), truth) for f in conv])
        if seeding == "axis":
            assert rep.counts.tried < cfg.search.paper_starts  # a seed per object side, not 48 random poses
            assert len(rep.detections) == 3
            for d in rep.detections:
                assert _on_an_object(d.T_base_object.to_matrix(), truth)
    assert share["axis"] > 0.6 and share["axis"] > 2 * share["random"], share
