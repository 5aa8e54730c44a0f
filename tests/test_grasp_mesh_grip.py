"""The hand measured on a mesh part (services.grasp.mesh_grip, candidates.grip_geometry on a mesh): the finger
pads' contacts, widths and limits on a box mesh, the palm and LRF against convex pieces (fcl's answer), and
mesh widths equal to the square pillar's formula where that formula is exact (wider, rightly, where the
pads see more than the closing line)."""

from __future__ import annotations

import math

import fcl
import numpy as np
import pytest

from common.collision.hand_check import hand_model
from common.collision.hand_cloud import swept_hand
from common.parts import GraspAxis, MeshModel, SquarePillarModel, Symmetry
from common.robot import GRIPPER
from common.se3 import make_T, rot_x, rot_y, rot_z
from services.grasp.candidates import IN_PART, NO_GRIP, OK, grip_geometry
from services.grasp.config import AntipodalConfig, HandConfig, PatternConfig
from services.grasp.frames import axis_frame
from services.grasp.mesh_grip import hand_in_part, pads, part_shape
from services.grasp.patterns import generate
from services.grasp.scenes import lying

CFG = AntipodalConfig()


def _box(tmp_path, sx: float, sy: float, sz: float, name: str = "box", **kw) -> MeshModel:
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_box(sx, sy, sz).translate((-sx / 2, -sy / 2, -sz / 2))
    mesh.compute_triangle_normals()
    path = tmp_path / f"{name}.stl"
    o3d.io.write_triangle_mesh(str(path), mesh)
    return MeshModel(str(path), model_id=name, **kw)


def _pads(model, T):
    return pads(part_shape(model), np.asarray(T)[None], CFG.margin_m, CFG.pad_step_m, CFG.contact_tol_m)


# the hand closing along x, approaching along -z: X_E = Y_E x Z_E = -y
ACROSS_X = make_T(np.column_stack([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))


def test_pads_find_the_contacts_width_and_patch_on_a_box(tmp_path):
    box = _box(tmp_path, 0.04, 0.03, 0.10)
    p = _pads(box, ACROSS_X)
    assert np.allclose(p.reach, 0.02, atol=1e-6) and np.allclose(p.width(), 0.04, atol=2e-6)
    assert np.allclose(p.angle, 0.0, atol=1e-3) and np.allclose(p.flatness, 1.0)
    assert (p.area > 0.9 * 0.024 * 0.08).all()  # the pads lie on the faces over the box's 30 x 100 mm
    assert np.isinf(p.limit).all()
    shifted = ACROSS_X.copy()
    shifted[0, 3] = 0.005  # the TCP 5 mm toward +x: the left finger meets the face 15 mm out, the right 25
    q = _pads(box, shifted)
    assert np.allclose(q.reach[0], [0.015, 0.025], atol=1e-6) and np.isclose(q.width()[0], 0.05, atol=2e-6)
    turned = ACROSS_X @ make_T(rot_z(math.radians(30)))  # closing at 30 deg across the face: an edge first
    assert (_pads(box, turned).angle[0] > math.radians(25)).any()


def test_part_beyond_the_open_fingers_is_a_limit_and_no_part_is_no_contact(tmp_path):
    long_box = _box(tmp_path, 0.15, 0.03, 0.03, "long")  # 75 mm each side of the TCP: beyond the open fingers
    p = _pads(long_box, ACROSS_X)
    open_face = GRIPPER.max_opening / 2 + GRIPPER.finger_thickness + CFG.margin_m
    assert (p.limit[0] < open_face).all()  # the part fills the fingers' place
    away = ACROSS_X.copy()
    away[2, 3] = 0.2  # the hand 200 mm above the box: the pads touch nothing
    assert np.isneginf(_pads(long_box, away).reach).all()


def test_the_palm_and_lrf_check_is_fcls_answer(tmp_path):
    model = _box(tmp_path, 0.05, 0.04, 0.12)
    shape = part_shape(model)
    rng = np.random.default_rng(0)
    T = np.array([make_T(rot_z(a) @ rot_y(b) @ rot_x(c), rng.uniform(-0.12, 0.12, 3))
                  for a, b, c in rng.uniform(-math.pi, math.pi, (400, 3))])
    hit, names = hand_in_part(shape, T, 0.0)
    swept = swept_hand(hand_model(GRIPPER.max_opening, include_lrf=True), round(2 * shape.radius_m + 0.01, 3))
    rows = [swept.names.index(n) for n in names]  # the palm and the LRF housing, stretched back
    centres, halves = swept.centres[rows], swept.halves[rows]
    part = fcl.CollisionObject(fcl.Box(0.05, 0.04, 0.12), fcl.Transform())
    exact = np.zeros_like(hit)
    for i, Ti in enumerate(T):
        for k in range(len(names)):
            box = fcl.CollisionObject(fcl.Box(*(2 * halves[k])), fcl.Transform(Ti[:3, :3], Ti[:3, :3] @ centres[k]
                                                                                + Ti[:3, 3]))
            exact[i, k] = fcl.collide(box, part, fcl.CollisionRequest(), fcl.CollisionResult())
    assert exact.any() and (~exact).any()
    assert np.array_equal(hit, exact)


@pytest.mark.parametrize("pattern", ["horizontal", "pitch", "roll", "yaw_end", "pitch_end"])
def test_mesh_widths_match_the_pillar_formula_where_it_is_exact(tmp_path, pattern):
    pillar = SquarePillarModel(0.04, 0.15)
    box = _box(tmp_path, 0.04, 0.04, 0.15)
    T_bo = lying(0.54, 0.0, 0.02, 0.3)
    c = generate(axis_frame(pillar, T_bo, np.array([0.45, 0.0, 0.5])), PatternConfig(), (pattern,))
    h = HandConfig()
    formula = grip_geometry(pillar, T_bo, c.T, h)
    mesh = grip_geometry(box, T_bo, c.T, h, CFG)
    touched = mesh.width > 0  # both pads meet the part
    assert touched.sum() >= 0.5 * len(c.T)
    if pattern == "yaw_end":  # Y_E turned off the faces' normal: a pad's edge meets the section first, wider
        assert (mesh.width[touched] >= formula.width[touched] - 2e-6).all()
        assert (mesh.width[touched] > formula.width[touched] + 1e-3).any()
    else:  # Y_E across the faces: the same width where the pads meet the part
        assert np.allclose(mesh.width[touched], formula.width[touched], atol=2e-6)
    assert set(np.unique(mesh.refused)) <= {OK, NO_GRIP, IN_PART}
    assert len(mesh.detail) == len(c.T) and all(d for d, r in zip(mesh.detail, mesh.refused, strict=True) if r)


def test_a_symmetric_mesh_with_a_declared_axis_rolls_instead_of_snapping_to_faces(tmp_path):
    axis = GraspAxis((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.075, 0.075))
    box = _box(tmp_path, 0.04, 0.04, 0.15, "square", symmetry=Symmetry(False, 4, True), axis=axis)
    frame = axis_frame(box, lying(0.54, 0.0, 0.02, 0.3), np.array([0.45, 0.0, 0.5]))
    assert frame.n_turns == 1  # a pillar would take its four face turns
    c = generate(frame, PatternConfig(), ("roll",))
    assert np.isclose(np.abs(c.angle).max(), PatternConfig().roll_max_rad) and (c.turn == 0).all()


def test_a_sliver_under_the_fingertip_is_not_deep(tmp_path):
    """A 6 mm plate whose top lies 1 mm above the fingertips (a grasp backed off to clear the table): the
    fingers close on its faces, but the part does not reach 1.5 mm up the fingers' own faces: not deep, no
    grip; 5 mm of the fingers over the plate: deep."""
    plate = _box(tmp_path, 0.04, 0.03, 0.006)
    T = ACROSS_X.copy()
    T[2, 3] = 0.003 - 0.001 + 0.02  # the fingertips (20 mm below the TCP along Z_E = -z) 1 mm under the top
    p = pads(part_shape(plate), T[None], CFG.margin_m, CFG.pad_step_m, CFG.contact_tol_m, 0.0015)
    assert np.allclose(p.reach, 0.02, atol=1e-6) and not p.deep.any()
    T[2, 3] -= 0.004
    assert pads(part_shape(plate), T[None], CFG.margin_m, CFG.pad_step_m, CFG.contact_tol_m, 0.0015).deep.all()


def test_a_grasp_whose_contacts_are_off_the_tcp_is_refused(tmp_path):
    """Measured where it ends up (a backed-off grasp), a TCP 10 mm off the middle of a 40 mm box: one finger
    would push the part 10 mm before the other touches: no grip, the offset named; centred: a grip."""
    from services.grasp.candidates import grip_geometry
    from services.grasp.config import HandConfig

    box = _box(tmp_path, 0.04, 0.03, 0.10)
    T_obj = np.eye(4)
    off = ACROSS_X.copy()
    off[0, 3] = 0.010
    g = grip_geometry(box, T_obj, np.stack([ACROSS_X, off]), HandConfig(), CFG, np.full(2, np.nan))
    assert g.detail[0] == "" and np.isclose(g.width[0], 0.04, atol=1e-5)
    assert "centred 10 mm off the TCP" in g.detail[1]
