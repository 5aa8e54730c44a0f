"""Recognition on the simulator's default scene (the paper's three cylinders, one across two), scanned by the
simulated wrist LRF from the cell's viewpoints: all three found near their settled poses, upper first, each
with the paper's error e (Eq. 1) under the threshold, as Table 1 and Fig. 14 report them."""

from __future__ import annotations

import numpy as np

from common.messages.recognition import RecognizeRequest
from common.messages.sim import ResetRequest, ScanRequest
from services.cell.config import CellConfig
from services.cell.session import scans_of, workspace
from services.recognition.config import RecognitionConfig
from services.recognition.core import recognize
from sim.core import SimCore
from sim.scene import paper_scene


def test_default_scene_all_three_cylinders_found_with_e():
    core = SimCore()
    assert core.reset(ResetRequest(scene=paper_scene())).ok
    cell = CellConfig()
    scan = core.scan(ScanRequest(viewpoints=cell.viewpoints))
    assert scan.ok
    lo, hi = workspace(cell, paper_scene().bin)
    req = RecognizeRequest(scans=scans_of(scan), model_ids=list(cell.model_ids), crop_min_m=lo, crop_max_m=hi)
    rep = recognize(req, RecognitionConfig())
    assert rep.ok, rep.reason
    truth = {o.name: o.T_base_object.to_matrix() for o in core.objects() if o.model_id.startswith("cylinder")}
    assert len(rep.detections) == 3
    matched = set()
    for d in rep.detections:
        T = d.T_base_object.to_matrix()
        name = min(truth, key=lambda n: np.linalg.norm(truth[n][:3, 3] - T[:3, 3]))
        matched.add(name)
        assert np.linalg.norm(truth[name][:3, 3] - T[:3, 3]) < 0.005, name
        assert abs(truth[name][:3, 2] @ T[:3, 2]) > np.cos(np.radians(5)), name
        assert 0 < d.e_mm < RecognitionConfig().search.e_threshold_mm and d.n_model_points > 0
    assert len(matched) == 3
    assert rep.detections[0].T_base_object.position_m[2] == max(d.T_base_object.position_m[2]
                                                                  for d in rep.detections)
