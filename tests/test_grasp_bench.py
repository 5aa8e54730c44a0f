"""The grasp bench: figures from a scan set in the bench format and from mesh parts beside the paper's cylinder,
JSON-able, rendered as a table; its default scan sets are simulated (the project's own data)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from grasp_parts import parts  # noqa: F401  (the session fixture)

from common.errors import ConfigError
from common.se3 import make_T, rot_y
from services.grasp import bench
from services.grasp.scenes import BENCH_MODELS, bench_requests, sampled_cloud


def test_grasp_figures_on_a_scan_set(tmp_path):
    T = [make_T(rot_y(np.pi / 2), np.array([0.0, y, 0.03])) for y in (-0.05, 0.05)]
    objs = [(f"c{i}", "cylinder", t) for i, t in enumerate(T)]
    cloud = sampled_cloud(objs, BENCH_MODELS).astype(np.float32)
    np.savez(tmp_path / "two_s2mm_1.npz", points=cloud, origins=np.zeros_like(cloud), truth_T=np.array(T),
             truth_model=np.array(["cylinder", "cylinder"]), models=np.array(json.dumps(BENCH_MODELS)),
             sigma_m=np.array(0.002))
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    args = p.parse_args(["--grasp-scans", str(tmp_path), "--no-grasp-sim", "--grasp-repeat", "1"])
    figures = bench.run(args)
    json.loads(json.dumps(figures, allow_nan=False))  # strict JSON: no NaN
    s = figures["grasp"]["sets"]["two_s2mm"]
    assert s["objects"] == 2 and s["with_grasp"] == 2 and s["candidates_median"] > 500
    assert 0 < sum(s["rejected_share"].values()) <= 1
    assert s["time_ms_median"] > 0 and figures["grasp"]["all"]["objects"] == 2
    assert s["no_grasp_ms_median"] is None  # both have a grasp
    assert "two_s2mm" in bench.render(figures)


def test_grasp_figures_on_mesh_parts_beside_the_cylinder(parts):  # noqa: F811
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    args = p.parse_args(["--grasp-scans", "", "--no-grasp-sim", "--grasp-repeat", "1", "--grasp-parts",
                         str(parts.source)])
    figures = bench.run(args)
    sets = figures["grasp"]["sets"]
    assert set(sets) == {"mesh_ref_cylinder", "mesh_l_angle", "mesh_bracket"}
    for name, s in sets.items():
        assert s["objects"] == 4 and s["with_grasp"] >= 3, name  # a part alone on the table
        assert s["rejected_share"].get("table", 0) > 0, name  # lying on it: every approach from below refused
    assert "mesh_ref_cylinder" in bench.render(figures)
def test_default_scan_sets_are_simulated_clutter_with_the_bin(tmp_path):
    files = bench.scan_files(bench.SIMULATED, tmp_path)
    assert [f.name for f in files] == ["clutter_s2mm_90000.npz", "clutter_s2mm_90001.npz", "clutter_s2mm_90002.npz"]
    reqs = bench_requests(files[0])
    assert len(reqs) == 5 and reqs[0].bin is not None and len(reqs[0].cloud) == 12000
    assert bench.scan_files("", tmp_path) == []


def test_a_scan_dir_without_scan_sets_is_named(tmp_path):
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    args = p.parse_args(["--grasp-scans", str(tmp_path / "nowhere"), "--no-grasp-sim"])
    with pytest.raises(ConfigError, match="nowhere"):
        bench.run(args)
