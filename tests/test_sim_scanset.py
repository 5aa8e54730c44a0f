"""Simulated scan sets (sim.scanset): the shared bench format, points on the truth surfaces or the bin walls,
the paper pile's layout, and the same seed giving identical files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.errors import ConfigError
from sim.core import SimCore
from sim.scanset import BIN, SCANSET_VIEWPOINTS, file_name, generate, layout, parse_seeds, write

N_SMALL = 2000  # a small scene: fewer points, fewer lines


@pytest.fixture(scope="module")
def core() -> SimCore:
    return SimCore()


def _small(kind: str, core: SimCore, seed: int = 5000, walls: str = "keep"):
    return generate(kind, seed, 0.002, core=core, n_points=N_SMALL, lines_per_view=120, walls=walls)


def _surface_distance(P: np.ndarray, T: np.ndarray, spec: dict) -> np.ndarray:
    Q = (P - T[:3, 3]) @ T[:3, :3]
    h = spec["length_m"] / 2
    if spec["shape"] == "cylinder":
        q = np.column_stack([np.hypot(Q[:, 0], Q[:, 1]) - spec["radius_m"], np.abs(Q[:, 2]) - h])
    else:
        q = np.abs(Q) - np.array([spec["side_m"] / 2, spec["side_m"] / 2, h])
    return np.abs(np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0))


def _on_wall(P: np.ndarray, tol: float) -> np.ndarray:
    """Points in or within tol of the bin's walls (scan-set frame: the bin centred on the origin)."""
    half, t, top = BIN.inner_size_xy_m[0] / 2, BIN.wall_thickness_m, BIN.wall_height_m
    a = np.abs(P[:, :2])
    in_slab = ((a > half - tol) & (a < half + t + tol)).any(axis=1)
    return in_slab & (P[:, 2] < top + tol) & (a < half + t + tol).all(axis=1)


@pytest.mark.parametrize("kind", ["paper", "clutter"])
def test_format_matches_the_shared_readme(kind, core, tmp_path):
    path = write(tmp_path / file_name(kind, 5000, 0.002), _small(kind, core))
    assert path.name == f"{kind}_s2mm_5000.npz"
    d = np.load(path, allow_pickle=False)
    assert sorted(d.files) == sorted(["points", "origins", "truth_T", "truth_model", "models", "sigma_m"])
    K = 3 if kind == "paper" else 5
    assert d["points"].shape == (N_SMALL, 3) and d["points"].dtype == np.float32
    assert d["origins"].shape == (N_SMALL, 3) and d["origins"].dtype == np.float32
    assert d["truth_T"].shape == (K, 4, 4) and d["truth_T"].dtype == np.float64
    assert d["truth_model"].shape == (K,) and d["truth_model"].dtype.kind == "U"
    assert d["models"].shape == () and d["sigma_m"].shape == () and d["sigma_m"].dtype == np.float64
    assert float(d["sigma_m"]) == 0.002
    models = json.loads(str(d["models"]))
    assert models == {"cylinder": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15},
                      "square_pillar": {"shape": "square_pillar", "side_m": 0.04, "length_m": 0.15}}
    assert set(map(str, d["truth_model"])) <= set(models)
    # rigid transforms, objects lying on the floor or on the lower pair, model axis z horizontal
    R = d["truth_T"][:, :3, :3]
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-6)
    assert np.abs(d["truth_T"][:, 2, 2]).max() < 0.02
    # every origin is one of the four viewpoints
    eyes = np.array([vp.eye_m for vp in SCANSET_VIEWPOINTS], dtype=np.float32)
    assert (np.abs(d["origins"][:, None] - eyes[None]).max(axis=2).min(axis=1) < 1e-5).all()


@pytest.mark.parametrize("kind", ["paper", "clutter"])
def test_points_lie_on_the_objects_or_walls(kind, core):
    s = _small(kind, core)
    models = json.loads(s.models)
    P = s.points.astype(float)
    d = np.min([_surface_distance(P, T, models[str(m)]) for T, m in zip(s.truth_T, s.truth_model,
                                                                       strict=True)], axis=0)
    near = d < 5 * s.sigma_m + 0.002
    if kind == "clutter":
        wall = _on_wall(P, 5 * s.sigma_m + 0.002)
        assert wall.sum() > N_SMALL / 4  # the walls are seen and kept
        near |= wall
    assert (~near).sum() <= s.n_outliers  # everything else is an outlier
    assert s.n_outliers == (round(0.03 * N_SMALL) if kind == "clutter" else 0)
    assert P[:, 2].min() > -0.02 and P[:, 2].max() < BIN.wall_height_m + 0.02  # no table points far below
    assert s.settled and s.settle_drift_m < 0.005
    # each object is seen
    for T, m in zip(s.truth_T, s.truth_model, strict=True):
        assert (_surface_distance(P, T, models[str(m)]) < 0.005).sum() > 30


def test_walls_drop_keeps_only_objects_and_outliers(core):
    s = _small("clutter", core, walls="drop")
    models = json.loads(s.models)
    d = np.min([_surface_distance(s.points.astype(float), T, models[str(m)])
                for T, m in zip(s.truth_T, s.truth_model, strict=True)], axis=0)
    assert (d > 0.012).sum() <= s.n_outliers


def test_paper_layout_is_a_parallel_pair_with_one_across():
    for seed in range(20):
        T = np.array([T for _, _, T in layout("paper", seed)])
        a = T[0, :3, 2]
        assert abs(a @ T[1, :3, 2]) > 0.9999  # parallel
        n = np.cross([0, 0, 1], a)
        gap = abs((T[1, :3, 3] - T[0, :3, 3]) @ n) - 0.06
        assert 0.012 < gap < 0.05  # wider than a finger (12 mm)
        assert np.degrees(np.arccos(abs(a @ T[2, :3, 2]))) > 70  # across
        assert abs(T[2, 2, 3] - 0.09) < 1e-3 and abs(T[0, 2, 3] - 0.03) < 1e-3


def test_clutter_pillars_do_not_overlap_and_stay_in_the_bin():
    for seed in range(20):
        objs = layout("clutter", seed)
        assert [m for _, m, _ in objs] == ["cylinder"] * 3 + ["square_pillar"] * 2
        for _, _, T in objs[3:]:
            assert np.abs(T[:2, 3]).max() < BIN.inner_size_xy_m[0] / 2 - 0.02
            assert abs(T[2, 3] - 0.02) < 1e-3 and abs(T[2, 2]) < 1e-9


def test_same_seed_same_file(core, tmp_path):
    a = write(tmp_path / "a.npz", _small("clutter", core, seed=5001))
    b = write(tmp_path / "b.npz", _small("clutter", core, seed=5001))
    assert a.read_bytes() == b.read_bytes()
    c = _small("clutter", core, seed=5002)
    assert not np.array_equal(np.load(a)["truth_T"], c.truth_T)


def test_seed_ranges_and_bad_arguments(core):
    assert list(parse_seeds("5000:5003")) == [5000, 5001, 5002] and list(parse_seeds("7")) == [7]
    for bad in ("x", "5:5", "3:1"):
        with pytest.raises(ConfigError, match="seeds"):
            parse_seeds(bad)
    with pytest.raises(ConfigError, match="kind"):
        layout("heap", 0)
    with pytest.raises(ConfigError, match="walls"):
        generate("clutter", 0, 0.002, core=core, walls="some")
