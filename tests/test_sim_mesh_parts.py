"""A mesh part in MuJoCo: one body, its true mesh for the LRF and the mass, one convex geom a piece for the
contacts; an L-angle rests on a leg, holds a pin in its corner and is gripped by a leg, as its shape."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from mesh_parts import L_THICKNESS_M, l_angle_legs, lying_on_leg, make_catalogue

from common.collision.convex import hull_piece
from common.messages.base import Pose
from common.messages.sim import LRFSpec, ObjectSpec, ResetRequest, SceneSpec
from common.parts import Catalogue
from common.se3 import inv, make_T, rot_x, rot_y, transform_points
from sim.core import SimCore
from sim.lrf import nod_poses, scan_lines
from sim.scripted import pick_request
from sim.viewpoints import look_at
from sim.world import OBJECT_DENSITY, OBJECT_GROUP, PIECE_GROUP, RAY_GROUPS, build_world


@pytest.fixture(scope="module")
def parts(tmp_path_factory) -> Catalogue:
    return make_catalogue(tmp_path_factory.mktemp("parts"))


@pytest.fixture(scope="module")
def cat(parts) -> Catalogue:
    pin = {"shape": "cylinder", "radius_m": 0.008, "length_m": 0.08}
    return Catalogue.from_specs({"pin": pin, "l_angle": parts.spec("l_angle")})


def _world(cat: Catalogue, objects: dict[str, tuple[str, np.ndarray]]):
    specs = tuple(ObjectSpec(name=n, model_id=m, T_base_object=Pose.from_matrix(T)) for n, (m, T) in objects.items())
    return build_world(SceneSpec(name="mesh", seed=0, objects=specs), cat)


def _l_inertia() -> np.ndarray:
    """The example L-angle's principal moments [kg m^2] at the objects' density, from its CAD definition:
    legs 40 x 5 and 5 x 35 mm (not overlapping), 90 mm long."""
    boxes = [((0.0, 0.0, 0.0), (0.040, 0.005, 0.090)), ((0.0, 0.005, 0.0), (0.005, 0.035, 0.090))]
    masses = [OBJECT_DENSITY * np.prod(s) for _, s in boxes]
    centres = [np.add(o, np.divide(s, 2)) for o, s in boxes]
    c = sum(m * x for m, x in zip(masses, centres, strict=True)) / sum(masses)
    inertia = np.zeros((3, 3))
    for m, x, (_, s) in zip(masses, centres, boxes, strict=True):
        own = m / 12 * np.diag([s[1] ** 2 + s[2] ** 2, s[0] ** 2 + s[2] ** 2, s[0] ** 2 + s[1] ** 2])
        r = x - c
        inertia += own + m * (r @ r * np.eye(3) - np.outer(r, r))
    return np.sort(np.linalg.eigvalsh(inertia))


def test_a_mesh_part_is_its_true_mesh_for_rays_and_mass_and_its_pieces_for_contacts(cat):
    L = cat.get("l_angle")
    w = _world(cat, {"l1": ("l_angle", lying_on_leg(L, (0.5, 0.0, 0.01))),
                     "pin": ("pin", make_T(t=np.array([0.3, 0.2, 0.02])))})
    m = w.model
    geoms = {m.geom(g).name: g for g in np.flatnonzero(m.geom_bodyid == w.object_bodies[0])}
    true_mesh = geoms.pop("l1/geom")
    assert sorted(geoms) == [f"l1/piece{k}" for k in range(len(L.convex_pieces))]
    assert m.geom_group[true_mesh] == OBJECT_GROUP and RAY_GROUPS[OBJECT_GROUP]
    assert m.geom_contype[true_mesh] == 0 and m.geom_conaffinity[true_mesh] == 0
    for g in geoms.values():
        assert m.geom_group[g] == PIECE_GROUP and not RAY_GROUPS[PIECE_GROUP] and m.geom_contype[g] == 1
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
    assert {w.geom_owner[g] for g in [true_mesh, *geoms.values()]} == {"l1"}
    b = w.object_bodies[0]
    assert m.body_mass[b] == pytest.approx(OBJECT_DENSITY * 33.75e-6, rel=1e-6)  # 375 mm^2 x 90 mm
    assert np.allclose(np.sort(m.body_inertia[b]), _l_inertia(), rtol=1e-4)
    # the primitives as before: one geom, its own mass at the same density
    pin = np.flatnonzero(m.geom_bodyid == w.object_bodies[1])
    assert [m.geom(g).name for g in pin] == ["pin/geom"] and m.geom_group[pin[0]] == OBJECT_GROUP
    assert m.body_mass[w.object_bodies[1]] == pytest.approx(OBJECT_DENSITY * np.pi * 0.008 ** 2 * 0.08)


def test_a_dropped_l_angle_comes_to_rest_on_a_leg_face(cat):
    L = cat.get("l_angle")
    legs = l_angle_legs(L)
    for tilt in (-0.45, 0.3, 0.6):
        T = lying_on_leg(L, (0.5, 0.0, 0.03))
        T[:3, :3] = rot_x(tilt) @ rot_y(0.15) @ T[:3, :3]
        w = _world(cat, {"l1": ("l_angle", T)})
        for _ in range(1500):  # 3 s
            mujoco.mj_step(w.model, w.data)
        R = w.object_poses()[0][:3, :3]
        down = min(np.degrees(np.arccos(np.clip(-(R @ n)[2], -1.0, 1.0))) for n in legs)
        low = float((transform_points(w.object_poses()[0], L.vertices))[:, 2].min())
        assert down < 1.0, (tilt, down)  # a leg's outer face flat on the table
        assert abs(low) < 5e-4 and w.object_speeds().max() < 1e-3, (tilt, low)


def test_a_pin_rolled_into_the_inner_corner_touches_both_legs(cat):
    """The L on one leg, a pin dropped over the lying leg; the table tilted 10 deg towards the upright leg
    (gravity turned): the pin rolls into the corner and rests against both legs, its contacts the L's."""
    L = cat.get("l_angle")
    a, b = l_angle_legs(L)
    T = lying_on_leg(L, (0.5, 0.0, 0.0005))
    # the inner corner: both legs' inner faces (their outer faces moved in by the thickness)
    da, db = (float((L.vertices @ n).max()) - L_THICKNESS_M for n in (a, b))
    corner = np.linalg.solve(np.array([a, b, [0.0, 0.0, 1.0]]), [da, db, 0.0])
    c = transform_points(T, corner[None])[0]
    T_pin = make_T(rot_y(np.pi / 2), c + np.array([0.0, -0.02, 0.015]))  # along x, over the lying leg
    w = _world(cat, {"l1": ("l_angle", T), "pin": ("pin", T_pin)})
    m, d = w.model, w.data
    m.opt.gravity[:] = 9.81 * np.array([0.0, np.sin(np.radians(10)), -np.cos(np.radians(10))])
    for _ in range(1500):
        mujoco.mj_step(m, d)
    m.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)  # the contacts of the resting bodies too
    mujoco.mj_forward(m, d)
    P = w.object_poses()
    c = transform_points(P[0], corner[None])[0]
    rest = c + 0.008 * np.array([0.0, -1.0, 1.0])  # one radius from each inner face
    assert np.linalg.norm(P[1][[1, 2], 3] - rest[[1, 2]]) < 5e-4, P[1][:3, 3] - rest
    pin_geom = m.geom("pin/geom").id
    normals = []
    for i in range(d.ncon):
        g1, g2 = d.contact.geom[i]
        if pin_geom in (g1, g2):
            other = g2 if g1 == pin_geom else g1
            assert w.geom_owner[other] == "l1" and m.geom(other).name.startswith("l1/piece")
            normals.append(np.abs(d.contact.frame[i][:3]))
    normals = np.array(normals)
    assert (normals[:, 2] > 0.99).any() and (normals[:, 1] > 0.99).any()  # the lying and the upright leg


def test_the_lrf_sees_the_true_surface_of_a_mesh_part(cat):
    L = cat.get("l_angle")
    T = lying_on_leg(L, (0.5, 0.0, 0.0))
    w = _world(cat, {"l1": ("l_angle", T)})
    mujoco.mj_forward(w.model, w.data)
    eye, target = np.array([0.5, -0.3, 0.35]), np.array([0.5, -0.015, 0.01])  # into the concavity
    poses = nod_poses(look_at(eye, target, np.array([1.0, 0.0, 0.0])), 0.5, 60)
    s = scan_lines(w.model, w.data, poses, LRFSpec(sigma_m=0.001, dropout=0.0), np.random.default_rng(0))
    body = w.object_bodies[0]
    mine = w.model.geom_bodyid[s.geom] == body
    assert mine.sum() > 300
    assert {w.model.geom(int(g)).name for g in s.geom[mine]} == {"l1/geom"}  # never a piece
    local = transform_points(inv(T), s.points[mine])
    sd = L.signed_distance(local)
    assert np.percentile(np.abs(sd), 99) < 0.004  # on the mesh within the 1 mm range noise
    # and into the corner, deep inside the L's convex hull (which a hull-shaped target would hide)
    assert (hull_piece(L.vertices).signed_distance_bound(local) < -0.005).sum() > 50


def test_a_top_down_grasp_grips_the_upright_leg_as_its_shape(parts):
    """The L lying on a leg; the fingers come down across the upright 5 mm leg, one of them into the
    concavity, close and lift: held, no slip, the gap the leg's thickness. With the L's convex hull as its
    only piece (the old geometry) the same grasp closes on the hull, 20 mm or more wide."""
    L = parts.get("l_angle")
    T = lying_on_leg(L, (0.5, 0.0, 0.0005))
    b_out = float((L.vertices @ l_angle_legs(L)[1]).max())
    G = make_T(np.column_stack([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
               np.array([T[0, 3], T[1, 3] + b_out - L_THICKNESS_M / 2, 0.030]))
    hull_spec = {k: v for k, v in parts.spec("l_angle").items() if k != "convex"}
    hull_cat = Catalogue.from_specs({**{k: parts.spec(k) for k in parts.ids}, "l_hull": hull_spec})
    gaps = {}
    for model_id, catalogue in (("l_angle", parts), ("l_hull", hull_cat)):
        core = SimCore(catalogue=catalogue)
        scene = SceneSpec(name="l", seed=0, objects=(ObjectSpec(name="l1", model_id=model_id,
                                                                T_base_object=Pose.from_matrix(T)),))
        assert core.reset(ResetRequest(scene=scene)).ok
        w = core.world
        req = pick_request(w.robot.q, G, "l1", hold_s=1.0)
        held: list = []
        t0, t_hold = w.data.time, req.times_s[-2]

        def on_state(_js, w=w, held=held, t0=t0, t_hold=t_hold):
            if w.data.time - t0 >= t_hold:
                held.append((inv(w.robot.tcp_pose()) @ w.object_poses()[0], w.robot.gripper_opening_m))

        core.on_joint_state = on_state
        rep = core.execute(req)
        assert rep.ok and rep.completed and rep.held == "l1" and rep.lifted_m > 0.12, rep.reason
        assert not rep.contacts, rep.contacts  # nothing but the target (whose contacts are its own)
        if model_id == "l_angle":
            assert np.linalg.norm(held[-1][0][:3, 3] - held[0][0][:3, 3]) < 0.002
        gaps[model_id] = held[-1][1]
    assert abs(gaps["l_angle"] - L_THICKNESS_M) < 0.001, gaps
    assert gaps["l_hull"] > 0.02, gaps
