"""End to end in the simulator: the planner's best grasp on each of the paper's cylinders (planned on a
real LRF scan, table points and all, with the settled poses as the fitted objects) picks it up, touching
nothing else. Picked in the paper's order: the upper cylinder first."""

from __future__ import annotations

import numpy as np

from common.messages.sim import ExecuteRequest, GripperEvent, ResetRequest, ScanRequest
from common.robot import Q_WAIT
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import request
from sim.core import SimCore
from sim.scene import paper_scene
from sim.scripted import tcp_ik


def _pick(q_now: np.ndarray, g, target: str) -> ExecuteRequest:
    """Waiting (opening to the grasp's finger gap) -> pre-grasp -> along the approach to the grasp -> close ->
    lift 15 cm -> hold."""
    T = g.T_base_hand.to_matrix()
    T_lift = T.copy()
    T_lift[2, 3] += 0.15
    q_pre, q = np.array(g.q_pregrasp_rad), np.array(g.q_rad)
    q_mid = tcp_ik(0.5 * (T + g.T_base_pregrasp.to_matrix()), q_pre)  # a point halfway along the approach
    q_lift = tcp_ik(T_lift, q)
    t = (0.0, 2.5, 3.3, 4.1, 5.0, 6.5, 7.0)
    return ExecuteRequest(times_s=t, q_rad=np.vstack([q_now, q_pre, q_mid, q, q, q_lift, q_lift]),
                          target=target, settle_s=0.0,
                          gripper=(GripperEvent(time_s=0.0, command="open", width_m=g.opening_m),
                                   GripperEvent(time_s=4.2, command="close")))


def test_planned_grasps_pick_the_paper_cylinders_in_turn():
    core = SimCore()
    reset = core.reset(ResetRequest(scene=paper_scene()))
    assert reset.ok
    drop_q = None
    for name in ("cyl_top", "cyl_left", "cyl_right"):
        scan = core.scan(ScanRequest())
        objs = [(o.name, o.model_id, o.T_base_object.to_matrix()) for o in core.objects()
                if np.hypot(o.T_base_object.position_m[0] - 0.54, o.T_base_object.position_m[1]) < 0.2]
        rep = plan_grasps(request(name, objs, scan.points, models={}), GraspConfig())
        assert rep.ok, (name, rep.reason)
        assert rep.grasps[0].opening_m < 0.1  # 'fit': the width plus the clearance
        out = core.execute(_pick(np.asarray(Q_WAIT if drop_q is None else drop_q), rep.grasps[0], name))
        assert out.ok and out.held == name and out.lifted_m > 0.1, (name, out.reason, out.held, out.lifted_m)
        assert not [c for c in out.contacts if c.other != name], (name, out.contacts)
        drop_q = np.asarray(out.q_final_rad)
        # put it down far from the pile and let go
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = (0.3, 0.45 if name != "cyl_left" else -0.45, 0.2)
        q_drop = tcp_ik(T, drop_q)
        out = core.execute(ExecuteRequest(times_s=(0.0, 3.0, 3.5), q_rad=np.vstack([drop_q, q_drop, q_drop]),
                                          gripper=(GripperEvent(time_s=3.1, command="open"),), settle_s=0.5))
        assert out.ok and out.held is None, (name, out.reason)
        drop_q = np.asarray(out.q_final_rad)
