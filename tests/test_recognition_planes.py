"""Environment planes: bin walls (thin, seen from both sides) removed without the floor among the points;
coplanar faces of objects never taken as environment."""

import numpy as np

from common.messages.recognition import RecognizeRequest, Scan
from common.parts import SquarePillarModel
from services.recognition.config import PreprocessConfig, RecognitionConfig
from services.recognition.core import recognize
from services.recognition.preprocess import preprocess

SENSORS = {"-x": [-0.45, 0, 0.35], "-y": [0, -0.45, 0.35], "+y": [0, 0.45, 0.35], "top": [0, 0, 0.6]}


def _face(axis: int, at: float, rng, spacing=0.005, half=0.25, height=0.15):
    u = np.arange(-half, half, spacing)
    z = np.arange(0.0, height, spacing)
    U, Z = np.meshgrid(u, z)
    p = np.zeros((U.size, 3))
    p[:, axis], p[:, 1 - axis], p[:, 2] = at, U.ravel(), Z.ravel()
    return p + rng.normal(0, 0.001, p.shape)


def _bin_without_floor(rng):
    """A 0.5 x 0.5 m bin, walls 0.15 m high and 1 cm thick, floor points removed; the sensors outside the
    walls at -x, -y and +y see those walls' outer faces and the opposite walls' inner faces."""
    faces = [  # (axis, position, the sensor that sees it)
        (0, -0.26, "-x"), (0, -0.25, "top"), (0, 0.25, "-x"),
        (1, -0.26, "-y"), (1, -0.25, "+y"), (1, 0.25, "-y"), (1, 0.26, "+y")]
    pts, org = [], []
    for axis, at, sensor in faces:
        p = _face(axis, at, rng)
        pts.append(p)
        org.append(np.tile(SENSORS[sensor], (len(p), 1)))
    return pts, org


def _pillar(T, rng):
    p, n = SquarePillarModel(0.04, 0.15).sample_surface(0.003, 0)
    p, n = p @ T[:3, :3].T + T[:3, 3], n @ T[:3, :3].T
    up = n[:, 2] > -0.5  # not the face on the floor
    return p[up] + rng.normal(0, 0.0005, (up.sum(), 3)), p[up] + 0.4 * n[up] + [0, 0, 0.3]


def test_bin_walls_seen_from_both_sides_removed_without_the_floor_and_object_found():
    rng = np.random.default_rng(0)
    pts, org = _bin_without_floor(rng)
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]])  # lying along x
    T[:3, 3] = [0.03, -0.05, 0.02]
    obj, obj_o = _pillar(T, rng)
    P, O = np.vstack([*pts, obj]), np.vstack([*org, obj_o])
    s = preprocess(P, O, PreprocessConfig(), (0.15, 0.04))
    assert len(s.environment) == 4  # the four inner faces; the three outer ones removed with them
    for plane, _ in s.environment:
        assert np.array([0.0, 0, 0.07]) @ plane[:3] + plane[3] > 0.2  # normal into the bin
    assert np.abs(s.full_points[:, :2]).max() < 0.24  # no wall point left
    assert len(s.full_points) > 0.9 * len(obj)
    spec = {"shape": "square_pillar", "side_m": 0.04, "length_m": 0.15}
    rep = recognize(RecognizeRequest(scans=[Scan(points=P, origins=O)], model_ids=["pillar"],
                                     models={"pillar": spec}), RecognitionConfig())
    assert len(rep.detections) == 1
    assert np.linalg.norm(rep.detections[0].T_base_object.to_matrix()[:3, 3] - T[:3, 3]) < 0.003


def test_pile_tops_and_faces_are_no_environment_without_a_floor():
    """Two pillars end to end: their coplanar tops and sides are longer than a model, but the pile is on
    both sides of them; with no floor among the points nothing is environment."""
    rng = np.random.default_rng(1)
    parts, origins = [], []
    for x0 in (-0.08, 0.08):
        T = np.eye(4)
        T[:3, :3] = np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]])
        T[:3, 3] = [x0, 0.0, 0.02]
        p, o = _pillar(T, rng)
        parts.append(p)
        origins.append(o)
    s = preprocess(np.vstack(parts), np.vstack(origins), PreprocessConfig(), (0.15, 0.06))
    assert s.planes_removed == 0
