"""Units of the paper's equations (Eq. 1, Eq. 2) and of the building blocks."""

import numpy as np

from common.parts import CylinderModel
from services.recognition.icp import ModelCloud, kabsch, refine
from services.recognition.nn import Index
from services.recognition.preprocess import voxel_downsample
from services.recognition.visibility import eq1_error_mm, facing_angle_rad, visible_mask


def test_eq2_facing_angle_and_mask():
    pts = np.array([[0, 0, 0.0], [0, 0, 0.0]])
    nrm = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    vp = np.array([0, 0, 1.0])  # above: sees the upward face only
    theta = facing_angle_rad(pts, nrm, vp)
    assert np.allclose(theta, [np.pi, 0.0])
    assert visible_mask(pts, nrm, vp[None]).tolist() == [True, False]
    assert visible_mask(pts, nrm, np.array([[0, 0, 1.0], [0, 0, -1.0]])).tolist() == [True, True]


def test_eq1_error_is_mean_distance_in_mm():
    scene = Index(np.array([[0, 0, 0.0], [1, 0, 0.0]]))
    model = np.array([[0, 0, 0.002], [1, 0, 0.004]])
    assert abs(eq1_error_mm(model, scene) - 3.0) < 1e-9
    assert eq1_error_mm(np.zeros((0, 3)), scene) == float("inf")


def test_kabsch_recovers_transform():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(50, 3))
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0] * np.array([1, 1, 1])
    if np.linalg.det(T[:3, :3]) < 0:
        T[:3, 0] *= -1
    T[:3, 3] = [0.1, -0.2, 0.3]
    assert np.allclose(kabsch(src, src @ T[:3, :3].T + T[:3, 3]), T, atol=1e-9)


def test_refine_recovers_cylinder_pose_from_offset_guess():
    m = CylinderModel(0.03, 0.15)
    mc = ModelCloud.sample(m, 0.004)
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, 0.03]
    T[:3, :3] = np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]])  # lying along base x
    p, n = m.sample_surface(0.003, 1)
    pts, nb = p @ T[:3, :3].T + T[:3, 3], n @ T[:3, :3].T
    seen = nb[:, 2] > -0.1  # the upper half and both caps, each seen from a sensor on its side
    pts, org = pts[seen], (pts + 0.4 * nb + [0, 0, 0.3])[seen]
    T0 = T.copy()
    T0[:3, 3] += [0.008, 0.006, -0.004]
    fit = refine(mc, pts, org, T0, 20, free_roll=True)
    assert np.linalg.norm(fit.T[:3, 3] - T[:3, 3]) < 5e-4
    assert abs(fit.T[:3, 2] @ T[:3, 2]) > np.cos(np.radians(0.5))


def test_voxel_downsample_keeps_origins():
    p = np.array([[0.0001, 0, 0], [0.0002, 0, 0], [0.05, 0, 0]])
    o = np.array([[0, 0, 1.0], [0, 0, 3.0], [1, 1, 1.0]])
    dp, do = voxel_downsample(p, o, 0.01)
    assert len(dp) == 2
    assert np.allclose(do[0], [0, 0, 2.0])
