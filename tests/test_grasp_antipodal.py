"""A mesh part's own grasp set (services.grasp.antipodal) on generated example parts: grasps found and
ranked, every one antipodal within the friction cone and the stroke, the hand clear of the part at the grasp
and along the approach, the L-angle taken across a leg, deterministic given the seed, cached at first use."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest
from grasp_parts import PARTS, build_parts, parts  # noqa: F401  (parts: the session fixture)

from common.collision.hand_check import count_hand_points, hand_model
from common.collision.hand_cloud import swept_hand
from common.robot import GRIPPER
from services.grasp.antipodal import grasp_set, sample_grasp_set, sample_part_grasps
from services.grasp.config import AntipodalConfig, HandConfig

CFG = AntipodalConfig()
CONE = math.atan(CFG.friction)


@pytest.fixture(scope="module")
def sampled(parts):  # noqa: F811
    return {name: sample_grasp_set(parts.get(name)) for name in PARTS}


def _scene(model):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(model.vertices.astype(np.float32)),
                        o3d.core.Tensor(model.triangles.astype(np.uint32)))
    v, f = model.vertices, model.triangles
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return scene, n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-18)


def _cast(scene, origins, dirs):
    import open3d as o3d

    ans = scene.cast_rays(o3d.core.Tensor(np.hstack([origins, dirs]).astype(np.float32)))
    return ans["t_hit"].numpy(), ans["primitive_ids"].numpy().astype(np.int64)


def test_grasps_are_found_ranked_bounded_and_accounted_for(sampled):
    for name, r in sampled.items():
        assert 50 <= len(r.grasps) <= CFG.max_grasps, (name, r.summary())
        q = [g.quality for g in r.grasps]
        assert q == sorted(q, reverse=True) and 0.0 <= min(q) and max(q) <= 1.0
        assert r.n_pairs >= 0.9 * r.n_samples  # flat-faced parts: nearly every point has its opposite face
        assert r.n_poses == 2 * CFG.n_approaches * r.n_pairs
        assert sum(r.dropped.values()) + len(r.grasps) == r.n_poses  # every pose kept or dropped for a reason
        text = r.summary()
        assert f"{len(r.grasps)} grasps kept" in text and "another surface under a finger first" in text


def test_every_grasp_is_antipodal_within_the_friction_cone_and_the_stroke(parts, sampled):  # noqa: F811
    for name, r in sampled.items():
        scene, normals = _scene(parts.get(name))
        T = np.array([g.T_object_tcp for g in r.grasps])
        w = np.array([g.width_m for g in r.grasps])
        assert np.allclose(T[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2), np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(T[:, :3, :3]), 1.0)
        assert (w > 0).all() and (w + 2 * CFG.min_clearance_m <= GRIPPER.max_opening).all()
        Y, c = T[:, :3, 1], T[:, :3, 3]
        for s in (1.0, -1.0):  # from 5 mm outside each contact, along the closing line toward the TCP
            t, pid = _cast(scene, c + s * (0.5 * w + 0.005)[:, None] * Y, -s * Y)
            assert np.allclose(t, 0.005, atol=1e-3), name  # the contact, halfway from the TCP
            cos = np.einsum("ij,ij->i", normals[pid], s * Y)  # the surface faces the finger ...
            assert (np.arccos(np.clip(cos, -1, 1)) <= CONE + 1e-6).all(), name  # ... within the cone


def test_the_hand_grown_by_the_margin_stays_out_of_the_part_at_the_grasp_and_along_the_approach(parts,  # noqa: F811
                                                                                                   sampled):
    h = HandConfig()
    for name, r in sampled.items():
        model = parts.get(name)
        surface, _ = model.sample_surface(0.001, seed=1)
        for g in r.grasps[::3]:
            fit = min(math.ceil((g.width_m + 2 * h.clearance_m) / h.opening_quantum_m - 1e-9) * h.opening_quantum_m,
                      GRIPPER.max_opening)
            for opening in (fit, GRIPPER.max_opening):  # the service opens to the fit or fully
                hand = swept_hand(hand_model(opening, include_lrf=True, margin_m=CFG.margin_m), h.pre_grasp_distance_m)
                counts = count_hand_points(g.T_object_tcp, surface, hand).counts[0]
                assert counts.sum() == 0, (name, dict(zip(hand.names, counts.tolist(), strict=True)))
                centres = hand.centres @ g.T_object_tcp[:3, :3].T + g.T_object_tcp[:3, 3]
                assert (model.signed_distance(centres) > 0).all()  # no part wholly inside the part either


def test_the_l_angle_is_grasped_across_a_leg_into_the_l(parts, sampled):  # noqa: F811
    model = parts.get("l_angle")
    half = np.asarray(model.half_extents_m)
    legs = [g for g in sampled["l_angle"].grasps if abs(g.width_m - 0.005) < 5e-4]  # across a 5 mm leg
    assert len(legs) >= 10
    into = []
    for g in legs:  # a finger inside the L's bounding box but in the air: a bounding box would refuse it
        hand = hand_model(min(g.width_m + 2 * HandConfig().clearance_m, GRIPPER.max_opening))
        fingers = [k for k, n in enumerate(hand.names) if n.startswith("finger")]
        centres = hand.centres[fingers] @ g.T_object_tcp[:3, :3].T + g.T_object_tcp[:3, 3]
        inside_box = (np.abs(centres) < half).all(axis=1)
        if (inside_box & (model.signed_distance(centres) > 0)).any():
            into.append(g)
    assert len(into) >= 3


class _Imported(NamedTuple):  # what binpick part add holds before the part is written: arrays, no file
    vertices: np.ndarray
    faces: np.ndarray
    convex_pieces: tuple


def test_any_watertight_mesh_with_its_pieces_gives_the_same_set(parts):  # noqa: F811
    model, cfg = parts.get("bracket"), AntipodalConfig(n_samples=200, max_grasps=40)
    a = sample_part_grasps(model, cfg, seed=1)
    b = sample_part_grasps(_Imported(model.vertices, model.triangles, model.convex_pieces), cfg, seed=1)
    assert len(a) == len(b) > 0 and all(np.array_equal(x.T_object_tcp, y.T_object_tcp) for x, y in zip(a, b,
                                                                                                      strict=True))


def test_the_set_is_deterministic_given_the_seed(parts):  # noqa: F811
    model, cfg = parts.get("l_angle"), AntipodalConfig(n_samples=200, max_grasps=40)
    a, b = sample_part_grasps(model, cfg, seed=3), sample_part_grasps(model, cfg, seed=3)
    assert len(a) == len(b) > 0
    assert all(np.array_equal(x.T_object_tcp, y.T_object_tcp) and x.quality == y.quality for x, y in zip(a, b,
                                                                                                        strict=True))
    c = sample_part_grasps(model, cfg, seed=4)
    assert not all(np.array_equal(x.T_object_tcp, y.T_object_tcp) for x, y in zip(a, c, strict=False))


def test_a_part_without_a_set_samples_one_once_and_a_stored_set_is_used(parts, tmp_path):  # noqa: F811
    model = parts.get("l_angle")
    assert model.grasps == ()
    first = grasp_set(model, CFG)
    assert len(first) > 0 and grasp_set(model, CFG) is first  # cached per model
    own = sample_part_grasps(model, AntipodalConfig(n_samples=100, max_grasps=12))
    stored = build_parts(tmp_path, ("l_angle",), {"l_angle": own}).get("l_angle")
    got = grasp_set(stored, CFG)
    assert len(got) == len(own)
    assert all(np.allclose(g.T_object_tcp, o.T_object_tcp, atol=1e-8) and abs(g.width_m - o.width_m) < 1e-6
               for g, o in zip(got, own, strict=True))
