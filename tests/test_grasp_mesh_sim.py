"""End to end in the simulator: the grasp planner's best grasp of a part's own grasp set across a given width
(planned on a real LRF scan, table points and all, the settled pose as the fitted object) picks the part off
the table: the L-angle across a leg (a finger reaching into its bounding box), the bracket across its base."""

from __future__ import annotations

import numpy as np
import pytest
from grasp_parts import parts, pick_request  # noqa: F401  (parts: the session fixture)

from common.collision.hand_check import hand_model
from common.messages.base import Pose
from common.messages.sim import ObjectSpec, ResetRequest, ScanRequest, SceneSpec
from common.robot import Q_WAIT
from common.se3 import inv, make_T, rot_z
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import lying, on_table, request
from sim.core import SimCore


@pytest.mark.slow
@pytest.mark.parametrize(("name", "turn", "width_m"), [("l_angle", 1, 0.005), ("bracket", 3, 0.040)])
def test_a_planned_antipodal_grasp_picks_the_part_off_the_table(parts, name, turn, width_m):  # noqa: F811
    core = SimCore(catalogue=parts)
    model = parts.get(name)
    T = on_table(model, lying(0.54, 0.0, 0.0, 0.5 * turn) @ make_T(rot_z(turn * np.pi / 2)))
    T[2, 3] += 0.003  # dropped from 3 mm, settled by physics
    reset = core.reset(ResetRequest(scene=SceneSpec(name=name, objects=(ObjectSpec(
        name="p", model_id=name, T_base_object=Pose.from_matrix(T)),))))
    assert reset.ok, reset.reason
    scan = core.scan(ScanRequest())
    objs = [(o.name, o.model_id, o.T_base_object.to_matrix()) for o in core.objects()]
    rep = plan_grasps(request("p", objs, scan.points, models={name: parts.spec(name)}, max_grasps=20),
                      GraspConfig())
    assert rep.ok, rep.reason
    assert {g.pattern for g in rep.grasps} == {"antipodal"}
    g = next(g for g in rep.grasps if abs(g.object_width_m - width_m) < 1e-3)  # the best one of that width
    if name == "l_angle":  # a finger reaches into the L's bounding box: a box would refuse the grasp
        hand = hand_model(g.opening_m)
        T_ot = inv(objs[0][2]) @ g.T_base_hand.to_matrix()
        grid = np.stack(np.meshgrid(*(np.linspace(-1, 1, 7),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        inside = False
        for k in (hand.names.index("finger_left"), hand.names.index("finger_right")):
            p = (hand.centres[k] + grid * hand.halves[k]) @ T_ot[:3, :3].T + T_ot[:3, 3]
            inside |= bool((np.abs(p) < model.half_extents_m).all(axis=1).any())
        assert inside
    out = core.execute(pick_request(np.asarray(Q_WAIT), g, "p"))
    assert out.ok and out.held == "p" and out.lifted_m > 0.1, (out.reason, out.held, out.lifted_m)
    assert not [c for c in out.contacts if c.other != "p"], out.contacts
