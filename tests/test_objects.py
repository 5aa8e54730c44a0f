"""Object models and the catalogue."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.errors import GeometryError, InvalidPose, UnknownModel
from common.parts import (
    CylinderModel,
    DegenerateSizeError,
    MeshLoadError,
    MeshModel,
    SquarePillarModel,
    load_catalogue,
    model_from_spec,
)
from common.se3 import make_T, rot_axis_angle, rot_x, rot_z


def test_catalogue_has_the_paper_models():
    cat = load_catalogue()
    cyl = cat.get("cylinder_r30_l150")
    assert isinstance(cyl, CylinderModel) and cyl.radius_m == 0.03 and cyl.length_m == 0.15
    pil = cat.get("pillar_s40_l150")
    assert isinstance(pil, SquarePillarModel) and pil.half_extents_m == (0.02, 0.02, 0.075)
    assert cyl.model_id == "cylinder_r30_l150"


def test_unknown_model_lists_known_ids():
    with pytest.raises(UnknownModel, match=r"nope.*cylinder_r30_l150.*pillar_s40_l150"):
        load_catalogue().get("nope")


def test_bench_spec_format():
    specs = {"a": {"shape": "cylinder", "radius_m": 0.03, "length_m": 0.15},
             "b": {"shape": "square_pillar", "side_m": 0.04, "length_m": 0.15}}
    assert model_from_spec(specs["a"]).mujoco_geom().size == (0.03, 0.075)
    assert model_from_spec(specs["b"]).mujoco_geom() == ("box", (0.02, 0.02, 0.075), None)
    with pytest.raises(GeometryError, match="sphere"):
        model_from_spec({"shape": "sphere"})
    with pytest.raises(GeometryError, match="length_m"):
        model_from_spec({"shape": "cylinder", "radius_m": 0.03})


@pytest.mark.parametrize("bad", [0.0, -0.01, float("nan"), float("inf"), "x"])
def test_degenerate_sizes_named(bad):
    with pytest.raises(DegenerateSizeError, match="radius_m"):
        CylinderModel(bad, 0.15)
    with pytest.raises(DegenerateSizeError, match="side_m"):
        SquarePillarModel(bad, 0.15)


@pytest.mark.parametrize("model", [CylinderModel(0.03, 0.15), SquarePillarModel(0.04, 0.15)])
def test_samples_on_surface_with_outward_normals(model):
    p, n = model.sample_surface(0.005)
    p2, _ = model.sample_surface(0.005)
    assert np.array_equal(p, p2)
    assert len(p) > 500
    assert np.abs(model.signed_distance(p)).max() < 1e-12
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    assert (model.signed_distance(p + 1e-3 * n) > 0).all()


def test_signed_distance_values():
    c = CylinderModel(0.03, 0.15)
    d = c.signed_distance(np.array([[0, 0, 0], [0.05, 0, 0], [0, 0, 0.1], [0.04, 0, 0.085]]))
    assert np.allclose(d, [-0.03, 0.02, 0.025, np.hypot(0.01, 0.01)])
    assert c.contains(np.array([[0.031, 0, 0]]), margin_m=0.002).all()
    b = SquarePillarModel(0.04, 0.15)
    assert np.allclose(b.signed_distance(np.array([[0, 0, 0], [0.03, 0, 0]])), [-0.02, 0.01])


def test_canonical_pose_is_a_class_invariant():
    rng = np.random.default_rng(1)
    for model in (CylinderModel(0.03, 0.15), SquarePillarModel(0.04, 0.15)):
        for _ in range(20):
            R = rot_axis_angle(rng.normal(size=3), rng.uniform(0, np.pi))
            T = make_T(R, rng.normal(size=3))
            c = model.canonical_pose(T)
            assert c[:3, 2] @ T[:3, 2] == pytest.approx(np.sign(c[:3, 2] @ T[:3, 2]))
            turn = rng.uniform(0, 2 * np.pi) if model.symmetry.continuous_z else np.pi / 2 * rng.integers(4)
            T2 = T.copy()
            T2[:3, :3] = R @ rot_z(turn) @ rot_x(np.pi * rng.integers(2))
            assert np.allclose(model.canonical_pose(T2), c, atol=1e-9)
    with pytest.raises(InvalidPose):
        CylinderModel(0.03, 0.15).canonical_pose(np.full((4, 4), np.nan))


def test_grasp_axis_and_extents():
    c = CylinderModel(0.03, 0.15)
    assert c.grasp_axis.direction == (0, 0, 1) and c.grasp_axis.span_m == (-0.075, 0.075)
    assert c.bounding_radius_m == pytest.approx(np.hypot(np.hypot(0.03, 0.03), 0.075))


def test_mesh_model_roundtrip(tmp_path):
    import open3d as o3d

    box = o3d.geometry.TriangleMesh.create_box(0.04, 0.04, 0.15)
    box.translate((-0.02, -0.02, -0.075))
    box.compute_triangle_normals()
    f = tmp_path / "box.stl"
    o3d.io.write_triangle_mesh(str(f), box)
    (tmp_path / "cat.json").write_text(json.dumps({"models": {"m": {"shape": "mesh", "file": "box.stl"}}}))
    m = load_catalogue(tmp_path / "cat.json").get("m")
    assert isinstance(m, MeshModel)
    assert np.allclose(m.half_extents_m, (0.02, 0.02, 0.075))
    p, n = m.sample_surface(0.005, seed=3)
    assert np.abs(SquarePillarModel(0.04, 0.15).signed_distance(p)).max() < 1e-6
    assert (SquarePillarModel(0.04, 0.15).signed_distance(p + 1e-3 * n) > 0).all()
    assert m.mujoco_geom().type == "mesh"
    assert np.allclose(m.signed_distance(np.array([[0, 0, 0]])), -0.02, atol=1e-6)


def test_unreadable_mesh_named(tmp_path):
    bad = tmp_path / "junk.stl"
    bad.write_bytes(b"not a mesh at all")
    with pytest.raises(MeshLoadError, match=r"junk\.stl"):
        MeshModel(str(bad))
    with pytest.raises(MeshLoadError, match=r"missing\.ply"):
        MeshModel(str(tmp_path / "missing.ply"))
    with pytest.raises(MeshLoadError, match=r"model\.step"):
        MeshModel(str(tmp_path / "model.step"))
