"""The record of one pick attempt (pure: from the planners' and the hardware's replies)."""

from __future__ import annotations

from common.messages.cell import PhaseTimes, PickRecord
from common.messages.grasp import GraspReply
from common.messages.path import PathReply
from common.messages.recognition import Detection
from common.messages.sim import ExecuteReply
from common.se3 import rpy_deg_from_matrix

__all__ = ["record"]


def record(cycle: int, attempt: int, oid: str, det: Detection, times: PhaseTimes, result: str, reason: str = "",
            grasps: GraspReply | None = None, plan: PathReply | None = None, exe: list[ExecuteReply] = (),
            ) -> PickRecord:
    T = det.T_base_object.to_matrix()
    g = grasps.grasps[plan.grasp_index] if grasps and plan and plan.ok and plan.grasp_index >= 0 else None
    last = exe[0] if exe else None
    lifted = exe[1].lifted_m if len(exe) > 1 else (last.lifted_m if last else 0.0)  # the transfer lifts
    # the hardware names what the hand touched, less the target it matched from the detected pose; touching the
    # object it ends up holding is the grasp itself
    mine = {x for e in exe for x in (e.held, e.target) if x is not None}
    contacts = tuple(f"{c.robot_part}~{c.other}" for e in exe for c in e.contacts if c.other not in mine)
    return PickRecord(
        cycle=cycle, attempt=attempt, object_id=oid, model_id=det.model_id, T_base_object=det.T_base_object,
        xyz_mm=tuple(float(x) for x in T[:3, 3] * 1e3), rpy_deg=tuple(float(a) for a in rpy_deg_from_matrix(T[:3, :3])),
        e_mm=det.e_mm, pattern=g.pattern if g else "", phi_s_rad=plan.phi_s_rad if plan and plan.ok else 0.0,
        planner=plan.planner if plan and plan.ok else "", times=times, result=result, reason=reason,
        held=last.held if last else None, lifted_m=lifted, contacts=contacts)
