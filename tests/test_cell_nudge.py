"""The nudge (services.cell.nudge): its geometry, its checks, and in the sim alone (no bus) a lying cylinder
against a bin wall rolled out far enough for the fingers."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.base import Pose
from common.messages.limits import joint_motion_problem
from common.messages.sim import BoxSpec, ExecuteRequest, GripperEvent, ObjectSpec, ResetRequest, ScanRequest, SceneSpec
from common.parts import load_catalogue
from common.robot import Q_WAIT
from common.se3 import make_T
from services.cell.nudge import neighbour_gaps, nudge_move, plan_nudge, wall_gaps

BIN = BoxSpec()  # inner 0.40 x 0.40 at (0.54, 0), walls 0.10 m
CAT = load_catalogue()
CYL, PIL = CAT.get("cylinder_r30_l150"), CAT.get("pillar_s40_l150")


def _lying(x, y, z, yaw_deg=0.0):
    """Model z (the long axis) along the base direction yaw_deg from +x, lying on the table."""
    a = np.radians(yaw_deg)
    axis = np.array([np.cos(a), np.sin(a), 0.0])
    side = np.array([-np.sin(a), np.cos(a), 0.0])
    R = np.column_stack([side, np.array([0.0, 0.0, 1.0]), axis])
    R[:, 1] = np.cross(R[:, 2], R[:, 0])
    return make_T(R, np.array([x, y, z]))


def test_wall_gaps_of_a_cylinder_along_the_left_wall():
    T = _lying(0.54, 0.20 - 0.03 - 0.004, 0.03)  # 4 mm from the left wall's inner face (y = 0.20)
    g = wall_gaps(CYL, T, BIN)
    assert g["left"] == pytest.approx(0.004, abs=1e-6)
    assert g["right"] == pytest.approx(0.40 - 0.06 - 0.004, abs=1e-6)


def test_plan_rolls_a_cylinder_away_from_the_wall_and_leaves_others_alone():
    T = _lying(0.54, 0.166, 0.03)
    plan = plan_nudge(CYL, T, BIN)
    assert plan is not None and plan.kind == "roll" and plan.wall == "left"
    above, on, dragged, risen = plan.poses
    assert np.allclose(plan.away_xy, (0.0, -1.0))
    assert dragged[1, 3] < on[1, 3] - 0.04  # the hand travels about twice the shift it wants
    assert on[2, 3] < above[2, 3] and risen[2, 3] > dragged[2, 3]
    assert plan_nudge(CYL, _lying(0.54, 0.0, 0.03), BIN) is None  # in the middle of the bin
    assert plan_nudge(CYL, _lying(0.54, 0.166, 0.09), BIN) is None  # lying on something, not on the floor
    assert plan_nudge(PIL, _lying(0.54, 0.178, 0.02), BIN).kind == "tip"


def test_the_move_is_refused_when_something_lies_in_the_way():
    T = _lying(0.54, 0.166, 0.03)
    plan = plan_nudge(CYL, T, BIN)
    free = nudge_move(plan, CYL, T, [], np.zeros((0, 3)), BIN, Q_WAIT, Q_WAIT)
    assert not free.reason, free.reason
    assert free.q_rad.shape[1] == 6 and np.all(np.diff(free.times_s) > 0)
    # within the hardware contract's joint limits, as the request carries the waypoints (float32)
    assert joint_motion_problem(free.times_s, free.q_rad.astype(np.float32).astype(float)) is None
    np.testing.assert_allclose(free.q_rad[0], Q_WAIT)
    blocker = ("obj1", CYL, _lying(0.54, 0.166 - 0.066, 0.03))  # a neighbour 6 mm off its far side
    blocked = nudge_move(plan, CYL, T, [blocker], np.zeros((0, 3)), BIN, Q_WAIT, Q_WAIT)
    assert "not clear" in blocked.reason and "obj1" in blocked.reason


def test_in_the_sim_a_cylinder_against_a_wall_rolls_out_far_enough_for_the_fingers():
    from sim.core import SimCore

    T = _lying(0.56, 0.20 - 0.03 - 0.002, 0.03)
    scene = SceneSpec(name="wall_cylinder", bin=BIN, objects=(
        ObjectSpec(name="cyl", model_id="cylinder_r30_l150", T_base_object=Pose.from_matrix(T)),
        ObjectSpec(name="pil", model_id="pillar_s40_l150", T_base_object=Pose.from_matrix(_lying(0.50, -0.08, 0.02))),
    ))
    core = SimCore()
    assert core.reset(ResetRequest(scene=scene)).ok
    w = core.world
    T0 = w.object_poses()[w.object_index("cyl")]
    gap0 = wall_gaps(CYL, T0, BIN)["left"]
    assert gap0 < 0.012  # no room for a finger
    seen = T0.copy()
    seen[:3, 3] += (0.002, -0.002, 0.001)  # as a detection would be
    plan = plan_nudge(CYL, seen, BIN)
    scan = core.scan(ScanRequest())
    cloud = scan.points[scan.points[:, 2] > 0.012]
    others = [("pil", PIL, w.object_poses()[w.object_index("pil")])]
    move = nudge_move(plan, CYL, seen, others, cloud, BIN, w.robot.q, Q_WAIT)
    assert not move.reason, move.reason
    rep = core.execute(ExecuteRequest(times_s=tuple(float(t) for t in move.times_s), q_rad=move.q_rad,
                                      gripper=(GripperEvent(time_s=0.0, command="close"),),
                                      target_pose=Pose.from_matrix(seen)))
    assert rep.ok and rep.completed and rep.target == "cyl"
    assert not rep.contacts, rep.contacts  # nothing but the target touched
    T1 = w.object_poses()[w.object_index("cyl")]
    assert wall_gaps(CYL, T1, BIN)["left"] > 0.02  # room for the 12 mm fingers and clearance
    assert abs(T1[2, 2]) < 0.2 and abs(T1[2, 3] - 0.03) < 0.003  # still lying on the floor


def test_in_the_sim_a_pillar_against_a_wall_tips_over_away_from_it():
    from sim.core import SimCore

    T = _lying(0.54, 0.20 - 0.02 - 0.001, 0.02)
    scene = SceneSpec(name="wall_pillar", bin=BIN, objects=(
        ObjectSpec(name="pil", model_id="pillar_s40_l150", T_base_object=Pose.from_matrix(T)),))
    core = SimCore()
    assert core.reset(ResetRequest(scene=scene)).ok
    w = core.world
    T0 = w.object_poses()[0]
    plan = plan_nudge(PIL, T0, BIN)
    assert plan.kind == "tip"
    scan = core.scan(ScanRequest())
    move = nudge_move(plan, PIL, T0, [], scan.points[scan.points[:, 2] > 0.012], BIN, w.robot.q, Q_WAIT)
    assert not move.reason, move.reason
    rep = core.execute(ExecuteRequest(times_s=tuple(float(t) for t in move.times_s), q_rad=move.q_rad,
                                      gripper=(GripperEvent(time_s=0.0, command="close"),), target="pil"))
    assert rep.ok and rep.completed and not rep.contacts
    T1 = w.object_poses()[0]
    assert wall_gaps(PIL, T1, BIN)["left"] > 0.03  # a quarter turn: one side width (40 mm) out
    assert abs(T1[2, 3] - 0.02) < 0.003  # lying on a face again


def test_a_cylinder_hemmed_in_by_a_neighbour_is_rolled_away_from_it():
    T = _lying(0.54, 0.0, 0.03)  # along x; a pillar beside it at +y, 4 mm off
    beside = ("obj1", PIL, _lying(0.55, 0.03 + 0.004 + 0.02, 0.02))
    g = neighbour_gaps(CYL, T, [beside])
    assert g["obj1"][0] == pytest.approx(0.004, abs=1e-6) and np.allclose(g["obj1"][1], (0, 1, 0))
    plan = plan_nudge(CYL, T, BIN, neighbours=[beside])
    assert plan.kind == "roll" and plan.wall == "neighbour obj1" and np.allclose(plan.away_xy, (0.0, -1.0))
    assert plan_nudge(CYL, T, BIN) is None  # no wall near
    # not a blocker: resting on it, beyond its end, far off; hemmed in on both sides: nowhere to roll
    assert plan_nudge(CYL, T, BIN, neighbours=[("on", PIL, _lying(0.54, 0.0, 0.08))]) is None
    assert plan_nudge(CYL, T, BIN, neighbours=[("end", PIL, _lying(0.54 + 0.075 + 0.08, 0.054, 0.02))]) is None
    assert plan_nudge(CYL, T, BIN, neighbours=[("far", PIL, _lying(0.54, 0.09, 0.02))]) is None
    other_side = ("obj2", CYL, _lying(0.54, -0.064, 0.03))
    assert plan_nudge(CYL, T, BIN, neighbours=[beside, other_side]) is None
    assert plan_nudge(PIL, _lying(0.54, 0.0, 0.02), BIN, neighbours=[beside]) is None  # cylinders only
    # the way it rolls is checked against the walls too
    Tw = _lying(0.54, -0.20 + 0.03 + 0.01, 0.03)  # 10 mm off the right wall, a pillar at +y
    wplan = plan_nudge(CYL, Tw, BIN, neighbours=[("obj1", PIL, _lying(0.55, Tw[1, 3] + 0.054, 0.02))])
    move = nudge_move(wplan, CYL, Tw, [], np.zeros((0, 3)), BIN, Q_WAIT, Q_WAIT)
    assert "not clear" in move.reason and "wall_-y" in move.reason
    open_right = BIN.model_copy(update={"walls": ("near", "far", "left")})  # a bin without that wall
    assert not nudge_move(wplan, CYL, Tw, [], np.zeros((0, 3)), open_right, Q_WAIT, Q_WAIT).reason


def test_in_the_sim_a_cylinder_beside_a_pillar_rolls_away_from_it():
    from sim.core import SimCore

    scene = SceneSpec(name="hemmed_cylinder", bin=BIN, objects=(
        ObjectSpec(name="cyl", model_id="cylinder_r30_l150", T_base_object=Pose.from_matrix(_lying(0.53, 0.0, 0.03))),
        ObjectSpec(name="pil", model_id="pillar_s40_l150",
                   T_base_object=Pose.from_matrix(_lying(0.53, 0.03 + 0.003 + 0.02, 0.02))),
    ))
    core = SimCore()
    assert core.reset(ResetRequest(scene=scene)).ok
    w = core.world
    T0, P0 = (w.object_poses()[w.object_index(n)] for n in ("cyl", "pil"))
    others = [("pil", PIL, P0)]
    assert neighbour_gaps(CYL, T0, others)["pil"][0] < 0.012  # no room for a finger
    plan = plan_nudge(CYL, T0, BIN, neighbours=others)
    scan = core.scan(ScanRequest())
    move = nudge_move(plan, CYL, T0, others, scan.points[scan.points[:, 2] > 0.012], BIN, w.robot.q, Q_WAIT)
    assert not move.reason, move.reason
    rep = core.execute(ExecuteRequest(times_s=tuple(float(t) for t in move.times_s), q_rad=move.q_rad,
                                      gripper=(GripperEvent(time_s=0.0, command="close"),), target="cyl"))
    assert rep.ok and rep.completed and not rep.contacts, rep.contacts
    T1, P1 = (w.object_poses()[w.object_index(n)] for n in ("cyl", "pil"))
    assert neighbour_gaps(CYL, T1, [("pil", PIL, P1)])["pil"][0] > 0.02  # room for the fingers
    assert np.linalg.norm(P1[:3, 3] - P0[:3, 3]) < 0.003  # the neighbour stayed
    assert abs(T1[2, 3] - 0.03) < 0.003  # still lying on the floor


def test_a_mesh_part_is_never_nudged_and_a_mesh_neighbour_is_its_pieces(tmp_path):
    """A nudge moves what it knows how to move: an L-angle against a wall gets no plan, and a move planned
    for a cylinder but handed a mesh part is refused, saying why. As a neighbour, a mesh part is its convex
    pieces: one beside the corridor leaves it clear, one lying across it blocks it, by name."""
    from mesh_parts import lying_on_leg, make_catalogue

    L = make_catalogue(tmp_path).get("l_angle")
    T_l = lying_on_leg(L, (0.54, 0.175, 0.0))
    assert min(wall_gaps(L, T_l, BIN).values()) < 0.02  # close enough to the left wall for a cylinder's nudge
    assert plan_nudge(L, T_l, BIN) is None
    T = _lying(0.54, 0.166, 0.03)
    plan = plan_nudge(CYL, T, BIN)
    refused = nudge_move(plan, L, T_l, [], np.zeros((0, 3)), BIN, Q_WAIT, Q_WAIT)
    assert "not a cylinder or a square pillar" in refused.reason and len(refused.q_rad) == 0
    beside = ("l1", L, lying_on_leg(L, (0.40, -0.12, 0.0)))
    assert not nudge_move(plan, CYL, T, [beside], np.zeros((0, 3)), BIN, Q_WAIT, Q_WAIT).reason
    across = ("l1", L, lying_on_leg(L, (0.54, 0.166 - 0.075, 0.0)))  # where the cylinder rolls to
    blocked = nudge_move(plan, CYL, T, [across], np.zeros((0, 3)), BIN, Q_WAIT, Q_WAIT)
    assert "not clear" in blocked.reason and "l1" in blocked.reason
