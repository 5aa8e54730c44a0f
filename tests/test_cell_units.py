"""The cell's pure parts and its resilience rules, on the in-memory bus."""

from __future__ import annotations

import numpy as np
import pytest

from common.bus_memory import MemoryBus
from common.messages.base import Pose, Reply, Request
from common.messages.path import PathReply, PathSegment
from common.messages.recognition import Detection
from common.messages.sim import ExecuteRequest, GripperEvent
from services.cell.calls import ResilientCaller, ServiceLost
from services.cell.choose import order_targets
from services.cell.trajectory import from_here, split_pick_place, with_target


def _det(x, y, z):
    return Detection(model_id="cylinder_r30_l150", T_base_object=Pose(position_m=(x, y, z)), e_mm=1.0,
                     n_model_points=10, inlier_fraction=1.0, n_explained=10, see_through=0.0)


def test_upper_first_then_nearest():
    dets = [_det(0.60, 0.0, 0.03), _det(0.50, 0.1, 0.03), _det(0.55, 0.0, 0.09), _det(0.45, 0.0, 0.085)]
    # the two upper ones (z 90 and 85 mm, within 20 mm), nearest first; then the lower ones, nearest first
    assert order_targets(dets) == [3, 2, 1, 0]
    assert order_targets(dets, "nearest") == [3, 1, 2, 0]
    assert order_targets([]) == []


def test_a_target_with_no_grasp_is_tried_again_once_the_pile_changed():
    from services.cell.loop import eligible, target_key

    dets = [_det(0.60, 0.0, 0.03), _det(0.50, 0.1, 0.03), _det(0.45, -0.1, 0.03)]
    unplanned = {target_key(dets[0]): 2}  # no grasp when 2 objects had been picked or nudged
    failures = {target_key(dets[1]): 3}  # three executed attempts failed
    assert eligible(dets, [0, 1, 2], failures, unplanned, 2, 3) == [2]  # the pile as it was: skipped
    assert eligible(dets, [0, 1, 2], failures, unplanned, 3, 3) == [0, 2]  # something moved: planned again
    assert eligible(dets, [0, 1, 2], failures, unplanned, 3, 4) == [0, 1, 2]


def test_split_pick_place_releases_only_after_the_transfer():
    q = np.tile(np.linspace(0, 1, 8)[:, None], (1, 6)).astype(np.float32)
    segs = [PathSegment(name=n, planner="direct", q_start_rad=(0,) * 6, q_end_rad=(0,) * 6, t_start_s=a, t_end_s=b)
            for n, a, b in [("to_pregrasp", 0, 1), ("approach", 1, 2), ("close", 2, 3), ("lift", 3, 4),
                            ("to_place", 4, 5), ("open", 5, 6), ("retreat", 6, 7)]]
    plan = PathReply(times_s=(0, 1, 2, 3, 4, 5, 6, 7), q_rad=q, segments=segs,
                     gripper=({"time_s": 0.2, "command": "open", "width_m": 0.08}, {"time_s": 2.5, "command": "close"},
                              {"time_s": 5.0, "command": "open"}))
    hint = Pose(position_m=(0.5, 0.0, 0.03))
    pick, transfer, release = split_pick_place(plan, hint)
    assert pick.target_pose == hint and pick.target is None and transfer.target_pose is None
    assert pick.gripper[0].width_m == 0.08  # the opening width survives the split
    # the pick ends at rest after the close; the lift and to_place are one motion
    assert pick.times_s == (0, 1, 2, 3) and [e.command for e in pick.gripper] == ["open", "close"]
    assert transfer.times_s == (0, 1, 2) and transfer.gripper == ()  # the open at the place is the release's
    np.testing.assert_allclose(transfer.q_rad[0], q[3])
    assert release.times_s == (0, 1, 2) and [(e.command, e.time_s) for e in release.gripper] == [("open", 0.0)]
    np.testing.assert_allclose(release.q_rad[0], q[5])
    assert with_target(transfer, "cyl_top").target == "cyl_top"


def test_a_back_off_starts_where_a_stopped_pick_left_the_arm():
    """A contact left the arm 0.073 rad short of the pick's end: the back-off leads in from there, smoothly
    and within the UR5e's limits (the hardware's schema checks them), then follows the plan unchanged."""
    q = np.tile(np.linspace(0, 1, 4)[:, None], (1, 6)).astype(np.float32)
    req = ExecuteRequest(times_s=(0.0, 1.0, 2.0, 3.0), q_rad=q, gripper=(GripperEvent(time_s=2.5, command="open"),))
    here = q[0].astype(float) + np.array([0.073, -0.05, 0.0, 0.02, 0.0, 0.0])
    out = from_here(req, here)
    np.testing.assert_allclose(out.q_rad[0], here, atol=1e-6)
    np.testing.assert_allclose(out.q_rad[-4:], q)
    lead = out.times_s[-4]
    assert 0.2 <= lead < 1.0 and np.allclose(np.array(out.times_s[-4:]) - lead, req.times_s)
    assert out.gripper[0].time_s == 2.5 + lead
    ExecuteRequest.model_validate(out.model_dump())  # within the joint speed and acceleration limits
    assert from_here(req, q[0].astype(float)) is req and from_here(req, None) is req
    assert from_here(req, np.zeros(0)) is req  # a refused pick reports no joints


class Ping(Request):
    pass


def test_a_vanished_stateless_service_is_waited_for_but_the_hardware_is_not():
    hub: dict = {}
    cli = MemoryBus(hub, "cell")
    waits = []
    caller = ResilientCaller(cli, retries=1, return_wait_s=0.1, on_wait=lambda s, why: waits.append(s),
                             stateful=("sim",))
    with pytest.raises(ServiceLost, match="physical state"):
        caller.call("sim/scan", Ping(), Reply, timeout_s=0.1)
    with pytest.raises(ServiceLost, match="did not come back"):
        caller.call("grasp/plan", Ping(), Reply, timeout_s=0.1)
    assert waits == ["grasp"]
    srv = MemoryBus(hub, "grasp")
    srv.serve("grasp/plan", Ping, lambda r: Reply())
    assert caller.call("grasp/plan", Ping(), Reply, timeout_s=0.1).ok
