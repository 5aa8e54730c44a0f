"""Building blocks of the recognition core: lookup grid, axial search, free space, selection, planes."""

import numpy as np
import pytest

from common.parts import CylinderModel, SquarePillarModel
from services.recognition.axial import axial_search
from services.recognition.config import PreprocessConfig
from services.recognition.icp import ModelCloud
from services.recognition.nn import GridIndex, Index
from services.recognition.preprocess import preprocess
from services.recognition.select import Candidate, greedy_select, nms, prune_explained
from services.recognition.verify import (
    deep_inside,
    deep_inside_along_z,
    see_through_rays,
    surface_distance_normal,
)


def test_grid_index_matches_exact_nearest():
    p, _ = CylinderModel(0.03, 0.15).sample_surface(0.004, 0)
    q = np.random.default_rng(0).uniform(-0.05, 0.05, (500, 3)) * [1, 1, 2]
    _i_g, d_g = GridIndex(p, 0.002, 0.025).nearest(q)
    _, d_e = Index(p).nearest(q)
    inside = np.isfinite(d_g)
    assert inside.mean() > 0.9
    assert np.abs(d_g[inside] - d_e[inside]).max() < 1e-3  # [m]; exact in most cells
    assert np.isinf(GridIndex(p, 0.002, 0.01).nearest(np.array([[1.0, 0, 0]]))[1][0])


def test_grid_index_outside_queries_get_minus_one_and_inf():
    p, _ = CylinderModel(0.03, 0.15).sample_surface(0.004, 0)
    g = GridIndex(p, 0.002, 0.01)
    q = np.array([[0.0, 0.0, 0.05], [1.0, 0, 0], [-1.0, 0, 0], [0.0, 0.0, -0.05]])
    idx, d = g.knn(q)
    assert (idx[[1, 2]] == -1).all() and np.isinf(d[[1, 2]]).all()
    assert (idx[[0, 3]] >= 0).all() and np.isfinite(d[[0, 3]]).all()
    _, d_e = Index(p).nearest(q[[0, 3]])
    assert np.allclose(g.nearest(q[[0, 3]])[1], d_e, atol=1e-3)


def test_deep_inside_matches_the_signed_distance():
    rng = np.random.default_rng(1)
    p = rng.normal(0, 0.05, (4000, 3))
    shifts = np.arange(-0.045, 0.045 + 1e-12, 0.006)
    for m in (CylinderModel(0.03, 0.15), SquarePillarModel(0.04, 0.15)):
        for depth in (0.0, 0.006):
            assert np.array_equal(deep_inside(m, p, depth), m.signed_distance(p) < -depth)
            q = (p[None] - shifts[:, None, None] * np.array([0.0, 0.0, 1.0])).reshape(-1, 3)
            assert np.array_equal(deep_inside_along_z(m, p, shifts, depth),
                                  (m.signed_distance(q) < -depth).reshape(len(shifts), -1))


def test_index_builds_lazily_and_answers_as_before():
    p = np.random.default_rng(2).uniform(-0.1, 0.1, (300, 3))
    ix = Index(p)
    assert ix._nns is None  # nothing built until asked
    i, d = ix.nearest(p[:5])
    assert (i == np.arange(5)).all() and np.allclose(d, 0)
    nb, _ = Index(p).radius(p[:5], 0.05, 8)
    assert (nb[:, 0] >= 0).all()
    assert Index(np.zeros((0, 3))).nearest(p[:2])[0].tolist() == [-1, -1]


def _pillar_scene(T):
    m = SquarePillarModel(0.04, 0.15)
    p, n = m.sample_surface(0.003, 0)
    keep = n[:, 1] > -0.5  # a few faces and both ends
    return m, p[keep] @ T[:3, :3].T + T[:3, 3], n[keep] @ T[:3, :3].T


def test_axial_search_undoes_a_shift_along_the_axis():
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.02]
    m, pts, nrm = _pillar_scene(T)
    mc = ModelCloud.sample(m, 0.005)
    T0 = T.copy()
    T0[:3, 3] += 0.014 * T[:3, 2]
    T1 = axial_search(m, mc, T0, pts, nrm, 0.006)
    assert abs((T1[:3, 3] - T[:3, 3]) @ T[:3, 2]) < 0.0025


@pytest.mark.parametrize("model", [CylinderModel(0.03, 0.15), SquarePillarModel(0.04, 0.15)])
def test_exact_surface_distance_and_normal(model):
    q = np.random.default_rng(3).uniform(-0.06, 0.06, (4000, 3)) * [1, 1, 2]
    d, n = surface_distance_normal(model, q)
    assert np.allclose(d, np.abs(model.signed_distance(q)), atol=1e-12)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # the normal is the gradient of the signed distance (checked away from the inner medial surfaces)
    h = 1e-6
    g = np.column_stack([(model.signed_distance(q + h * e) - model.signed_distance(q - h * e)) / (2 * h)
                         for e in np.eye(3)])
    smooth = np.linalg.norm(g, axis=1) > 0.999
    assert smooth.mean() > 0.9
    assert np.allclose(n[smooth], g[smooth], atol=1e-4)


def test_axial_search_is_not_fooled_by_the_model_samples_at_edges():
    """Side points only (no cap points seen), the fit off by a fraction of the model's sample spacing: the
    exact surface's normals find the ends from the side points' extent, whatever the samples' lattice, and
    the middle of the plateau of equal scores is taken."""
    m = SquarePillarModel(0.04, 0.15)
    p, n = m.sample_surface(0.005, 1)
    keep = (np.abs(n[:, 2]) < 0.5) & (n[:, 1] > 0.5)  # one side face
    assert keep.sum() <= 800  # all of them scored
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.15, 0.02]
    mc = ModelCloud.sample(m, 0.005)
    for off in (-0.0031, 0.0027, 0.0043):
        T0 = T.copy()
        T0[:3, 3] += off * T[:3, 2]
        T1 = axial_search(m, mc, T0, p[keep] + T[:3, 3], n[keep], 0.006, step_m=0.001)
        assert abs((T1[:3, 3] - T[:3, 3]) @ T[:3, 2]) <= 0.0011


def test_see_through_counts_rays_crossing_the_solid():
    m = CylinderModel(0.03, 0.15)
    T = np.eye(4)
    origins = np.tile([0.0, 0.0, 1.0], (3, 1))
    points = np.array([[0.0, 0, -0.5], [0.5, 0, -0.5], [0.0, 0, 0.2]])  # through, beside, short of it
    T[:3, :3] = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # axis along base y: the ray crosses it
    assert see_through_rays(m, T, points, origins, 0.006) == 1


def _cand(mid, x, explained, score):
    T = np.eye(4)
    T[0, 3] = x
    return Candidate(mid, T, np.asarray(explained), 1.0, 0.0, score)


def test_nms_prune_and_greedy_selection():
    models = {"c": CylinderModel(0.03, 0.15)}
    a = _cand("c", 0.0, range(0, 100), 100.0)
    dup = _cand("c", 0.005, range(0, 90), 90.0)  # same object: suppressed
    b = _cand("c", 0.2, range(100, 180), 80.0)
    shifted = _cand("c", 0.05, range(20, 110), 70.0)  # mostly a's points
    assert nms([a, dup, b]) == [a, b]
    assert prune_explained([a, b, shifted]) == [a, b]
    inside = _cand("c", 0.01, range(200, 300), 60.0)  # explains new points but sits inside a
    assert greedy_select([a, b, inside], models, 50, 0.12, 10) == [a, b]


def test_table_plane_removed_objects_kept():
    rng = np.random.default_rng(0)
    g = np.linspace(-0.3, 0.3, 150)
    X, Y = np.meshgrid(g, g)
    table = np.column_stack([X.ravel(), Y.ravel(), rng.normal(0, 0.001, X.size)])
    _m, obj, _ = _pillar_scene(np.eye(4) @ np.diag([1, 1, 1, 1.0]) + np.array(
        [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0.1], [0, 0, 0, 0]]))
    pts = np.vstack([table, obj])
    org = np.tile([0.0, 0.0, 0.8], (len(pts), 1))
    s = preprocess(pts, org, PreprocessConfig(), (0.15, 0.04))
    assert s.planes_removed == 1
    assert np.all(s.full_points[:, 2] > 0.005)
    assert len(s.full_points) > 0.8 * len(obj)


def test_plane_across_pile_tops_is_not_environment():
    """Two pillars side by side make a coplanar top longer than a model: it is no table (the layout
    allows only planes perpendicular to the table, or parallel and farther away, once a table is found)."""
    rng = np.random.default_rng(1)
    g = np.linspace(-0.3, 0.3, 150)
    X, Y = np.meshgrid(g, g)
    table = np.column_stack([X.ravel(), Y.ravel(), rng.normal(0, 0.001, X.size)])
    parts = [table]
    origins = [np.tile([0.0, 0.0, 0.8], (len(table), 1))]
    for x0 in (-0.08, 0.08):  # two pillars end to end along x, tops at z = 0.04, sides coplanar too
        T = np.eye(4)
        T[:3, :3] = np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]])
        T[:3, 3] = [x0, 0.0, 0.02]
        _, p, n = _pillar_scene(T)
        up = n[:, 2] > -0.5  # not the face on the table
        parts.append(p[up])
        origins.append(p[up] + 0.4 * n[up] + [0, 0, 0.3])  # each face seen from its own side
    pts, org = np.vstack(parts), np.vstack(origins)
    s = preprocess(pts, org, PreprocessConfig(), (0.15, 0.06))
    assert s.planes_removed == 1  # the table only
    assert (np.abs(s.full_points[:, 2] - 0.04) < 0.003).sum() > 200  # the pillar tops are kept
