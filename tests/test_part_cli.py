"""``binpick part add | list | show | remove``: a CAD export goes in, bad input is one line and a non-zero exit
with nothing half-written, relative paths mean the same from any working directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from common.parts import load_catalogue
from common.parts.examples import example_mesh, write_example_stl

REPO = Path(__file__).resolve().parents[1]


def binpick(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=cwd or REPO, capture_output=True,
                          text=True, timeout=300, env=env)


def _write_stl(path: Path, v: np.ndarray, f: np.ndarray) -> Path:
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
    m.compute_triangle_normals()
    path.parent.mkdir(parents=True, exist_ok=True)
    assert o3d.io.write_triangle_mesh(str(path), m)
    return path


def _one_line_error(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("binpick: "), r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def _nothing_left(cat: Path, allowed: set[str]) -> None:
    left = {p.name for p in cat.iterdir()} if cat.exists() else set()
    assert left <= allowed, left  # no temporary directory of a failed add


@pytest.mark.slow
def test_a_cad_export_goes_in_and_is_listed_shown_and_removed(tmp_path):
    stl = write_example_stl("l_angle", tmp_path / "in" / "angle.stl")
    cat = tmp_path / "cat"
    r = binpick("part", "add", str(stl), "--name", "angle", "--catalogue", str(cat))
    assert r.returncode == 0, r.stderr
    part = cat / "angle"
    for f in ("part.json", "mesh.stl", "grasps.json", "convex/00.stl"):
        assert (part / f).is_file(), f
    model = load_catalogue(cat).get("angle")
    assert len(model.convex_pieces) >= 2 and len(model.grasps) > 10  # the legs apart; grasps sampled
    assert np.allclose(sorted(2 * np.abs(model.vertices).max(axis=0) * 1e3)[-1], 90.0, atol=15)
    listed = json.loads(binpick("part", "list", "--json", "--catalogue", str(cat)).stdout)
    mine = [p for p in listed["parts"] if p["shape"] == "mesh"]  # beside the built-in primitives
    assert [p["name"] for p in mine] == ["angle"] and mine[0]["grasps"] > 10 and mine[0]["convex_pieces"] >= 2
    shown = json.loads(binpick("part", "show", "angle", "--json", "--catalogue", str(cat)).stdout)
    assert shown["info"]["unit"] == "mm" and "mesh.stl" in shown["files"]
    _one_line_error(binpick("part", "add", str(stl), "--name", "angle", "--catalogue", str(cat)), "exists already")
    assert binpick("part", "add", str(stl), "--name", "angle", "--catalogue", str(cat), "--force").returncode == 0
    assert binpick("part", "remove", "angle", "--catalogue", str(cat)).returncode == 0
    _nothing_left(cat, set())
    _one_line_error(binpick("part", "remove", "angle", "--catalogue", str(cat)), "no part named 'angle'")


@pytest.mark.slow
def test_bad_input_is_one_line_and_leaves_nothing(tmp_path):
    cat = tmp_path / "cat"
    v, f = example_mesh("l_angle")
    bad = {
        "missing": (tmp_path / "nope.stl", ("no such file",)),
        "format": (tmp_path / "part.step", ("unknown mesh format",)),
        "empty": (tmp_path / "empty.stl", ("no triangles",)),
        "open": (_write_stl(tmp_path / "open.stl", v, f[1:]), ("not watertight",)),
        "unit": (_write_stl(tmp_path / "big.stl", v, f), ("larger than the bin", "unit")),
    }
    (tmp_path / "part.step").write_text("ISO-10303-21;\n")
    (tmp_path / "empty.stl").write_bytes(b"")
    for case, (path, words) in bad.items():
        args = ["part", "add", str(path), "--name", f"p_{case}", "--catalogue", str(cat)]
        if case == "unit":
            args += ["--unit", "cm"]  # a 90 mm part read as 90 cm: 0.9 m long
        _one_line_error(binpick(*args), *words)
    _nothing_left(cat, set())
    _one_line_error(binpick("part", "add", str(path), "--name", "1bad", "--catalogue", str(cat)), "part name")


@pytest.mark.slow
def test_relative_paths_mean_the_same_from_any_working_directory(tmp_path):
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    elsewhere.mkdir()
    write_example_stl("l_angle", work / "cad" / "angle.stl")
    r = binpick("part", "add", "cad/angle.stl", "--name", "angle", "--catalogue", "parts", cwd=work)
    assert r.returncode == 0, r.stderr
    os.chdir(elsewhere)
    try:
        cat = load_catalogue(work / "parts")
        spec = cat.spec("angle")
        assert Path(spec["file"]).is_absolute() and Path(spec["file"]).is_file()
        assert all(Path(p).is_absolute() for p in spec["convex"])
        from common.parts import model_from_spec

        assert len(model_from_spec(spec, "angle").convex_pieces) >= 2  # a spec sent to another process works
    finally:
        os.chdir(REPO)
    listed = json.loads(binpick("part", "list", "--json", "--catalogue", "../work/parts", cwd=elsewhere).stdout)
    assert [p["name"] for p in listed["parts"] if p["shape"] == "mesh"] == ["angle"]
