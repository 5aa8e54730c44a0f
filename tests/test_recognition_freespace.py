"""The raw-cloud free-space test of a mesh part's pose (``services/recognition/freespace.py``): the right pose
confirms the cloud, a turned one (a bolt end for end, an L-angle a quarter turn off) is seen through; the
convex pieces' ray clipping is exact; a pile of mixed parts is found within tolerance with no false part."""

from __future__ import annotations

import numpy as np
import pytest
from mesh_parts import make_catalogue

from common.messages.base import Pose
from common.messages.recognition import RecognizeRequest, Scan
from common.messages.sim import BoxSpec, ObjectSpec, ResetRequest, ScanRequest, SceneSpec
from common.se3 import make_T, rot_x, rot_y, rot_z
from services.recognition.config import RecognitionConfig
from services.recognition.core import recognize
from services.recognition.freespace import free_space, full_rays
from services.recognition.icp import ModelCloud
from services.recognition.preprocess import preprocess
from services.recognition.score import score_scene
from services.recognition.verify import ray_set, see_through_rays

PARTS = ("l_angle", "bracket", "hex_bolt")
CROP = ((0.3, -0.24, -0.03), (0.78, 0.24, 0.3))


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    return make_catalogue(tmp_path_factory.mktemp("parts"), PARTS)


def _scan(catalogue, placed):
    """Settle the placed parts in a bin in the simulator and scan them from the cell's views."""
    from sim.core import SimCore

    objects = tuple(ObjectSpec(name=f"p{i}", model_id=mid, T_base_object=Pose.from_matrix(T))
                    for i, (mid, T) in enumerate(placed))
    scene = SceneSpec(name="freespace", seed=5, objects=objects, dropoff=None,
                      bin=BoxSpec(center_xy_m=(0.54, 0.0), inner_size_xy_m=(0.40, 0.40)))
    core = SimCore(catalogue=catalogue)
    reset = core.reset(ResetRequest(scene=scene))
    assert reset.ok, reset.reason
    return core.scan(ScanRequest()), [(o.model_id, o.T_base_object.to_matrix()) for o in reset.objects]


def _scene(catalogue, scan):
    cfg = RecognitionConfig()
    pre = cfg.preprocess.model_copy(update={"crop_min_m": CROP[0], "crop_max_m": CROP[1]})
    return preprocess(np.asarray(scan.points, float), np.asarray(scan.origins, float), pre, (0.1, 0.06), 0)


def _lying(model, x: float, y: float, yaw: float, which: int) -> np.ndarray:
    R = (rot_y(np.pi / 2), rot_x(np.pi / 2))[which]
    lo = (np.asarray(model.vertices) @ R.T)[:, 2].min()
    return make_T(rot_z(yaw) @ R, np.array([x, y, -lo + 0.002]))


@pytest.mark.parametrize(("part", "which", "turn"), [
    ("hex_bolt", 0, np.diag([1.0, -1.0, -1.0])),  # end for end: the head where the shaft ends
    ("l_angle", 1, rot_z(np.pi / 2)),  # a quarter turn about the axis normal to both flanges
    ("bracket", 0, np.diag([-1.0, 1.0, -1.0])),  # a half turn about its y axis
])
def test_a_turned_pose_of_an_asymmetric_part_is_seen_through(catalogue, part, which, turn):
    model = catalogue.get(part)
    scan, truth = _scan(catalogue, [(part, _lying(model, 0.54, 0.0, 0.4, which))])
    scene = _scene(catalogue, scan)
    cfg = RecognitionConfig()
    mf = ModelCloud.sample(model, cfg.search.fine_spacing_m, 0, k=12)
    rays = full_rays(scene)
    T = truth[0][1]
    T_turned = T.copy()
    T_turned[:3, :3] = T[:3, :3] @ turn
    right, wrong = free_space(model, mf, T, rays), free_space(model, mf, T_turned, rays)
    limit = cfg.search.max_free_space_share
    assert right.share < 0.5 * limit, right
    assert wrong.share > limit, wrong
    assert right.score(cfg.search.free_space_weight) > wrong.score(cfg.search.free_space_weight)


def test_piece_culling_counts_the_same_rays_as_every_piece(catalogue):
    """The rays clipped only to the pieces their line meets: the same count as clipping each to every piece,
    and as sampling the exact signed distance along them."""
    model = catalogue.get("l_angle")
    rng = np.random.default_rng(4)
    origins = rng.uniform(-0.3, 0.3, (600, 3)) + np.array([0.0, 0.0, 0.5])
    points = rng.uniform(-0.05, 0.05, (600, 3))
    T = make_T(rot_x(0.3) @ rot_z(0.5), np.array([0.0, 0.0, 0.0]))
    got = see_through_rays(model, T, points, origins, 0.002, unit=ray_set(points, origins)[2:])
    d = points - origins
    ts = np.linspace(0.0, 1.0, 4000)[None, :, None]
    samples = origins[:, None, :] + ts * d[:, None, :]
    stop = (np.linalg.norm(d, axis=1) - 0.002)[:, None] >= ts[..., 0] * np.linalg.norm(d, axis=1)[:, None]
    q = (samples.reshape(-1, 3) - T[:3, 3]) @ T[:3, :3]
    inside = (model.signed_distance(q) < -0.002).reshape(len(points), -1) & stop
    assert got > 20
    assert abs(got - int(inside.any(axis=1).sum())) <= 2  # the sampling misses grazing chords only


def test_mixed_pile_found_within_tolerance_without_false_parts(catalogue):
    placed = [("l_angle", _lying(catalogue.get("l_angle"), 0.47, 0.09, 0.3, 1)),
              ("bracket", _lying(catalogue.get("bracket"), 0.61, 0.10, 1.2, 0)),
              ("hex_bolt", _lying(catalogue.get("hex_bolt"), 0.50, -0.10, -0.5, 0)),
              ("hex_bolt", _lying(catalogue.get("hex_bolt"), 0.62, -0.04, 2.0, 0)),
              ("bracket", _lying(catalogue.get("bracket"), 0.45, -0.01, 2.4, 1))]
    scan, truth = _scan(catalogue, placed)
    specs = {m: catalogue.spec(m) for m in PARTS}
    rep = recognize(RecognizeRequest(scans=[Scan(points=scan.points, origins=scan.origins)], model_ids=list(PARTS),
                                     models=specs, crop_min_m=CROP[0], crop_max_m=CROP[1], seed=0),
                    RecognitionConfig())
    assert rep.ok, rep.reason
    dets = [(d.model_id, d.T_base_object.to_matrix()) for d in rep.detections]
    scored = score_scene(dets, truth, {m: "mesh" for m in PARTS}, {m: catalogue.get(m) for m in PARTS})
    errors = [(t["model_id"], round(t.get("mssd_mm", -1), 1)) for t in scored["truths"]]
    assert all(t["found"] for t in scored["truths"]), errors
    assert scored["false"] == 0
    assert all(t["mssd_mm"] < 0.1 * 2e3 * catalogue.get(t["model_id"]).bounding_radius_m
               for t in scored["truths"]), errors
