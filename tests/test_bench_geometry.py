"""The geometry benchmark runs and reports every figure (small sizes here; the real run is the CLI)."""

from __future__ import annotations

import argparse
import json

from common import bench_geometry


def test_bench_geometry_small_run():
    p = argparse.ArgumentParser()
    bench_geometry.add_arguments(p)
    args = p.parse_args(["--poses", "40", "--repeats", "1"])
    f = bench_geometry.run(args)
    json.dumps(f)
    for key in bench_geometry.GOALS:
        assert f[key] > 0
    assert f["n_points"] == 9000
    text = bench_geometry.render(f)
    assert "IK" in text and "octree" in text


def test_paper_pile_cloud_is_deterministic():
    a, _ = bench_geometry.paper_pile_cloud(9000, 0)
    b, _ = bench_geometry.paper_pile_cloud(9000, 0)
    assert a.shape == (9000, 3) and (a == b).all()
