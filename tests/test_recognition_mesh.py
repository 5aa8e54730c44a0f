"""Recognition of parts of any shape (CAD meshes): point-pair-feature starts, the same fit and verification,
poses recovered within the BOP tolerance (MSSD <= 10 % of the diameter), no flipped fits, no false ones."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mesh_parts import make_catalogue

from common.messages.base import Pose
from common.messages.recognition import RecognizeRequest, Scan
from common.messages.sim import BoxSpec, ObjectSpec, ResetRequest, ScanRequest, SceneSpec
from common.se3 import make_T, rot_x, rot_y, rot_z
from services.recognition.config import RecognitionConfig
from services.recognition.core import recognize
from services.recognition.ppf import PPFModel, ppf_seeds
from services.recognition.score import mesh_errors, score_scene

PARTS = ("l_angle", "bracket", "hex_bolt")


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    return make_catalogue(tmp_path_factory.mktemp("parts"), PARTS)


def _lying(model, x: float, y: float, yaw: float, which: int) -> np.ndarray:
    """A pose resting roughly on one of the part's sides (``which``: 0 on x, 1 on -x, 2 on y), yawed."""
    R = (rot_y(np.pi / 2), rot_y(-np.pi / 2), rot_x(np.pi / 2))[which]
    lo = (np.asarray(model.vertices) @ R.T)[:, 2].min()
    return make_T(rot_z(yaw) @ R, np.array([x, y, -lo + 0.002]))


def _scan(catalogue, placed) -> tuple[object, list]:
    """Settle the placed parts in the simulator (in a bin) and scan them from the cell's four views."""
    from sim.core import SimCore

    objects = tuple(ObjectSpec(name=f"p{i}", model_id=mid, T_base_object=Pose.from_matrix(T))
                    for i, (mid, T) in enumerate(placed))
    scene = SceneSpec(name="mesh_parts", seed=3, objects=objects, dropoff=None,
                      bin=BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.40, 0.40)))
    core = SimCore(catalogue=catalogue)
    reset = core.reset(ResetRequest(scene=scene))
    assert reset.ok, reset.reason
    return core.scan(ScanRequest()), [(o.model_id, o.T_base_object.to_matrix()) for o in reset.objects]


def _recognise(catalogue, scan, model_ids):
    specs = {m: catalogue.spec(m) for m in model_ids}
    req = RecognizeRequest(scans=[Scan(points=scan.points, origins=scan.origins)], model_ids=list(model_ids),
                           models=specs, crop_min_m=(0.3, -0.24, -0.03), crop_max_m=(0.78, 0.24, 0.3), seed=0)
    rep = recognize(req, RecognitionConfig())
    assert rep.ok, rep.reason
    return rep


def test_ppf_votes_recover_a_part_from_its_own_surface(catalogue):
    model = catalogue.get("bracket")
    ppf = PPFModel.build(model, 0.005)
    T = make_T(rot_z(0.7) @ rot_x(1.1), np.array([0.5, 0.1, 0.05]))
    p, n = model.sample_surface(0.004, 5)
    up = (n @ T[:3, :3].T)[:, 2] > -0.3  # roughly what a sensor above sees
    seeds = ppf_seeds(p[up] @ T[:3, :3].T + T[:3, 3], n[up] @ T[:3, :3].T, ppf, 80, np.random.default_rng(0))
    best = min(mesh_errors(model, S, T)["mssd_mm"] for S in seeds[:5])
    assert best < 0.15 * 2e3 * model.bounding_radius_m  # one of the first starts is near the pose


def test_mixed_parts_found_without_false_ones(catalogue):
    placed = [("l_angle", _lying(catalogue.get("l_angle"), 0.46, 0.08, 0.3, 2)),
              ("bracket", _lying(catalogue.get("bracket"), 0.60, 0.10, 1.2, 0)),
              ("hex_bolt", _lying(catalogue.get("hex_bolt"), 0.50, -0.10, -0.5, 0)),
              ("bracket", _lying(catalogue.get("bracket"), 0.64, -0.08, 2.4, 2))]
    scan, truth = _scan(catalogue, placed)
    rep = _recognise(catalogue, scan, PARTS)
    dets = [(d.model_id, d.T_base_object.to_matrix()) for d in rep.detections]
    scored = score_scene(dets, truth, {m: "mesh" for m in PARTS}, {m: catalogue.get(m) for m in PARTS})
    errors = [(t["model_id"], round(t.get("mssd_mm", -1), 1)) for t in scored["truths"]]
    assert all(t["found"] for t in scored["truths"]), errors
    assert scored["false"] == 0
    assert json.dumps(rep.model_dump(mode="json"))  # the reply goes on the wire as it is


def test_a_bolt_is_not_fitted_end_for_end(catalogue):
    """The head is the only thing telling a bolt's two ends apart: a fit with the head where the shaft ends
    explains most points within the inlier distance too, and must lose to the right one."""
    bolt = catalogue.get("hex_bolt")
    placed = [("hex_bolt", _lying(bolt, 0.52, y, yaw, 0)) for y, yaw in ((-0.08, 0.4), (0.0, 2.0), (0.09, -1.1))]
    scan, truth = _scan(catalogue, placed)
    rep = _recognise(catalogue, scan, ("hex_bolt",))
    assert len(rep.detections) == 3
    for _, T in truth:
        D = min((d.T_base_object.to_matrix() for d in rep.detections),
                key=lambda D, T=T: np.linalg.norm(D[:3, 3] - T[:3, 3]))
        e = mesh_errors(bolt, D, T)
        assert e["rot_deg"] < 25 and e["mssd_mm"] < 7.5, e  # never the half turn (~180 deg, MSSD ~70 mm)
