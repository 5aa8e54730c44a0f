"""The path planner with a mesh part: an L-angle is its convex pieces in the collision world (other object or
target) and as the held part on the flange, not its bounding box; a thin part lying on the table can be
lifted (the table sees it shrunk as a primitive is)."""

from __future__ import annotations

import numpy as np
import pytest
from mesh_parts import L_THICKNESS_M, l_angle_regions, lying_on_leg, make_catalogue

from common.collision.environment import obstacle_items
from common.collision.primitives import Obstacle, coal_geometry, obstacles_from_model
from common.ik import ik_tcp
from common.messages.base import Pose
from common.messages.path import PathObject
from common.parts import Catalogue
from common.robot import Q_WAIT, T_FLANGE_TCP
from common.se3 import make_T, rot_x, rot_y, rot_z
from services.path.checker import SceneChecker
from services.path.config import PathConfig
from services.path.robot_parts import Part, held_parts, link_poses
from services.path.scene import build_world, held_checker, transit_checker


@pytest.fixture(scope="module")
def cat(tmp_path_factory) -> Catalogue:
    parts = make_catalogue(tmp_path_factory.mktemp("parts"))
    pin = {"shape": "cylinder", "radius_m": 0.003, "length_m": 0.3}
    return Catalogue.from_specs({"pin": pin, "l_angle": parts.spec("l_angle")})


def _probe(T: np.ndarray, half_m: float = 0.003) -> Part:
    """A small box fixed in the base frame (link 0: it does not move with q)."""
    size = (half_m,) * 3
    return Part("probe", 0, "box", size, T, float(np.linalg.norm(size)), coal_geometry("box", size))


def test_a_probe_in_the_concavity_is_free_and_one_in_a_leg_hits_the_object(cat):
    L = cat.get("l_angle")
    T = make_T(rot_z(0.4) @ rot_y(0.3), np.array([0.5, 0.1, 0.2]))
    env = obstacle_items(obstacles_from_model(L, T, "l1", 0.0))
    free, solid = (p @ T[:3, :3].T + T[:3, 3] for p in l_angle_regions(L))
    for p in free:
        assert not SceneChecker([_probe(make_T(t=p))], env, -1.0, self_collision=False).check(Q_WAIT).collides
    for p in solid:
        res = SceneChecker([_probe(make_T(t=p))], env, -1.0, self_collision=False).check(Q_WAIT)
        assert res.collides and {h.other for h in res.hits} == {"l1"}


def _line_q(T_tcp0: np.ndarray, d: np.ndarray, dist_m: float, n: int = 41) -> np.ndarray:
    """Joints (n, 6) along the TCP line T_tcp0 + s d, s in [-dist, dist], each the IK branch nearest the last."""
    out, q = [], None
    for s in np.linspace(-dist_m, dist_m, n):
        T = T_tcp0.copy()
        T[:3, 3] += s * d
        sol = ik_tcp(T)
        cand = sol.q[0][sol.valid[0]]
        ref = Q_WAIT if q is None else q
        cand = ref + (cand - ref + np.pi) % (2 * np.pi) - np.pi
        q = cand[np.argmin(np.abs(cand - ref).sum(axis=1))]
        out.append(q)
    return np.array(out)


def test_the_held_l_angle_passes_a_pin_in_its_concavity(cat):
    """The L held 15 cm below the TCP, its long axis along the TCP's x, slides 3 cm either way along it past
    a thin pin that lies in its concavity along the same axis: free with its pieces on the flange, blocked
    with its old stand-in (its bounding box shrunk the same); a pin through a leg blocks it, by name."""
    L = cat.get("l_angle")
    T_tcp = make_T(rot_x(np.pi), np.array([0.45, 0.1, 0.35]))  # pointing down
    T_flange = T_tcp @ np.linalg.inv(T_FLANGE_TCP)
    T_flange_obj = np.linalg.inv(T_flange) @ T_tcp @ make_T(rot_y(np.pi / 2), np.array([0.0, 0.0, 0.15]))
    Q = _line_q(T_tcp, T_tcp[:3, 0], 0.03)
    T_obj0 = link_poses(Q[20:21])[0, 7] @ T_flange_obj  # at the middle of the line
    held = held_parts(L, T_flange_obj, 0.004, "held:l1")
    assert len(held) == len(L.convex_pieces) and {p.name for p in held} == {"held:l1"}
    free, solid = l_angle_regions(L)
    for spot, blocked in ((free[np.argmax(L.signed_distance(free))], False), (solid[0], True)):
        p = spot.copy()
        p[2] = 0.0
        pin = obstacle_items([Obstacle("pin", "cylinder", (0.003, 0.15), T_obj0 @ make_T(t=p))])
        chk = SceneChecker(held, pin, -1.0, self_collision=False)
        res = chk.check_many(Q)
        assert res.collides == blocked, res
        collides = chk.predicate()  # the sampling fallback's C++ predicate: the same answers
        assert [collides(q) for q in Q[::5]] == [chk.check(q).collides for q in Q[::5]]
        if blocked:
            assert {(h.part, h.other) for h in res.result.hits} == {("held:l1", "pin")}
        else:  # the bounding box the held L was before, shrunk by the same 4 mm: it hits the pin
            half = tuple(h - 0.004 for h in L.half_extents_m)
            box = Part("held:l1", 7, "box", half, T_flange_obj, float(np.linalg.norm(half)), coal_geometry("box", half))
            assert SceneChecker([box], pin, -1.0, self_collision=False).check_many(Q).collides


def _scene(cat: Catalogue, pin_spot: np.ndarray | None):
    """The L lying on a leg at x = 0.5 m, optionally a pin in its concavity, and the top-down grasp pose
    across its upright leg (fingertips 10 mm above the table, over the lying leg)."""
    L = cat.get("l_angle")
    T = lying_on_leg(L, (0.5, 0.0, 0.0))
    objs = [PathObject(object_id="l1", model_id="l_angle", T_base_object=Pose.from_matrix(T))]
    if pin_spot is not None:
        T_pin = T @ make_T(t=pin_spot)
        objs.append(PathObject(object_id="pin", model_id="pin", T_base_object=Pose.from_matrix(T_pin)))
    b_out = float((L.vertices @ np.array([-1.0, -1.0, 0.0]) / np.sqrt(2)).max())
    G = make_T(np.column_stack([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
               np.array([T[0, 3], T[1, 3] + b_out - L_THICKNESS_M / 2, 0.030]))
    return objs, G


def test_a_thin_l_angle_lying_on_the_table_is_lifted_past_a_pin_in_its_concavity(cat):
    """Through the request's world (``build_world``): the L held by its upright 5 mm leg, a pin lying in
    the concavity over its other leg. The held L (pieces shrunk as far as a 5 mm leg allows, the table
    seeing them shrunk by the whole 4 mm) is free at the grasp and along a 5 cm vertical lift until the lying
    leg meets the pin; the transit context sees the target as its grown pieces, named by its id."""
    L = cat.get("l_angle")
    free, _ = l_angle_regions(L, n=200)
    T0 = lying_on_leg(L, (0.5, 0.0, 0.0))
    # a spot over the lying leg, away from the upright one (the fingers close there)
    world_pts = free @ T0[:3, :3].T + T0[:3, 3]
    spot = free[np.argmin(world_pts[:, 1])].copy()
    spot[2] = 0.0
    cfg = PathConfig()
    objs, G = _scene(cat, spot)
    world = build_world(np.zeros((0, 3)), objs, "l1", cat, cfg)
    assert {e.name for e in world.target} == {"l1"} and len(world.target) == len(L.convex_pieces)
    q_grasp = _line_q(G, np.zeros(3), 0.0, n=1)[0]
    held = held_checker(world, q_grasp, 0.02, cfg, width_m=L_THICKNESS_M)
    assert not held.check(q_grasp).collides, held.check(q_grasp).describe()
    rise = np.linspace(0.0, 0.05, 51)
    hits = []
    for s in rise:
        T = G.copy()
        T[2, 3] += s
        hits.append(held.check(_line_q(T, np.zeros(3), 0.0, n=1)[0]))
    first = next(i for i, h in enumerate(hits) if h.collides)
    assert {(h.part, h.other) for h in hits[first].hits} == {("held:l1", "pin")}, hits[first]
    # the lying leg (its top 5 mm up, shrunk by 1.5 mm) meets the 3 mm pin once it has risen by the gap
    gap = world_pts[np.argmin(world_pts[:, 1]), 2] - 0.003 - (L_THICKNESS_M - 0.0015)
    assert gap > 0.005 and abs(rise[first] - gap) <= 0.0015, (rise[first], gap)
    # without the table slack the thin leg, shrunk by 1.5 mm only, would sit 2.5 mm too low
    parts = [p._replace(table_slack_m=0.0) if p.name == "held:l1" else p for p in held.parts]
    bare = SceneChecker(parts, held.env, 0.0, cfg.table_margin_m, cfg.self_collision)
    assert {h.other for h in bare.check(q_grasp).hits} >= {"table"}
    # the transit context: the open hand coming down onto the target meets its grown pieces, by its id
    hit = transit_checker(world, 0.1, cfg).check(q_grasp)
    assert hit.collides and "l1" in {h.other for h in hit.hits}


def test_a_pick_of_an_l_angle_by_its_upright_leg_plans_end_to_end(cat):
    """``plan_path`` with a mesh target and its measured points: the approach past the lying leg, the lift
    and the place are planned (the target's pieces, its points, the held pieces all in play)."""
    from common.messages.path import PathGrasp, PathRequest
    from services.path.core import plan_path

    L = cat.get("l_angle")
    objs, G = _scene(cat, None)
    T = objs[0].T_base_object.to_matrix()
    pts, _ = L.sample_surface(0.003, 0)
    cloud = (pts @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
    grasp = PathGrasp(T_base_tcp=Pose.from_matrix(G), opening_m=0.03, object_width_m=L_THICKNESS_M)
    rep = plan_path(PathRequest(grasps=[grasp], q_current_rad=tuple(Q_WAIT), cloud=cloud, objects=objs,
                                target_id="l1"), PathConfig(), cat)
    assert rep.ok, (rep.reason, rep.rejections)
    assert {"approach", "lift"} <= {s.name for s in rep.segments}
