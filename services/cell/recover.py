"""Recovery moves of the cell's loop (``services.cell.loop``): a nudge of an object the two-finger grasp cannot
take, its geometry and checks from ``services.cell.nudge``, executed on the hardware and recorded."""

from __future__ import annotations

import itertools
import time

import numpy as np

from common.messages.cell import PhaseTimes
from common.messages.recognition import Detection
from common.messages.sim import ExecuteRequest, GripperEvent
from common.robot import Q_WAIT
from services.cell.nudge import nudge_move, plan_nudge
from services.cell.records import record
from services.cell.session import Session

__all__ = ["nudge_target"]


def nudge_target(s: Session, oid: str, det: Detection, objs, cloud: np.ndarray, bin_spec, times: PhaseTimes,
           attempt: int, from_neighbour: bool = False) -> bool:
    """No grasp because of a bin wall (``from_neighbour``: of a neighbour lying beside it): roll the object away
    from it with the closed hand, if it is a kind the config allows, the budget is not used up and the move is
    clear (``services.cell.nudge``). True if the hardware moved (re-scan)."""
    nc = s.cfg.nudge
    if not nc.enabled or bin_spec is None or sum(s.nudges.values()) >= nc.per_session:
        return False
    if from_neighbour and not nc.from_neighbours:
        return False
    model = s.catalogue.get(det.model_id)
    T = det.T_base_object.to_matrix()
    others = [(i, s.catalogue.get(d.model_id), d.T_base_object.to_matrix()) for i, d in objs if i != oid]
    plan = plan_nudge(model, T, bin_spec, max_gap_m=nc.max_gap_m, target_gap_m=nc.target_gap_m,
                      press_m=nc.press_m, table_z_m=s.cfg.table_z_m, neighbours=others if from_neighbour else None)
    if plan is None or plan.kind not in nc.kinds:
        return False
    along = np.array([-plan.away_xy[1], plan.away_xy[0]]) @ T[:2, 3]
    nkey = f"{det.model_id}@{'neighbour' if from_neighbour else plan.wall}:{round(along / 0.05)}"
    if s.nudges.get(nkey, 0) >= nc.per_object:
        return False
    t0 = time.perf_counter()
    move = nudge_move(plan, model, T, others, cloud, bin_spec, np.asarray(s.q_now), Q_WAIT, s.cfg.table_z_m)
    t_plan = time.perf_counter() - t0
    where = f"{plan.gap_m * 1e3:.0f} mm from " + (plan.wall if from_neighbour else f"the {plan.wall} wall")
    what = f"{oid} {det.model_id} {where}"
    if move.reason:
        s.emit("nudge", ok=False, duration_s=t_plan, message=f"{what}: no nudge, {move.reason}")
        return False
    s.nudges[nkey] = s.nudges.get(nkey, 0) + 1
    req = ExecuteRequest(times_s=tuple(float(x) for x in move.times_s), q_rad=move.q_rad.astype(np.float32),
                         gripper=(GripperEvent(time_s=0.0, command="close"),), target_pose=det.T_base_object)
    exe, t_exe = s.execute("nudge", req)
    done = exe.ok and exe.completed
    s.emit("nudge", ok=done, duration_s=t_plan + t_exe,
           message=f"{what}: {plan.kind} away from it along {np.round(plan.away_xy, 2).tolist()}, "
           f"{'done' if done else exe.reason or 'not completed'}")
    if not done and exe.duration_s > 0:  # a protective stop: the arm is where it stopped; back out upwards
        _back_out(s, np.asarray(exe.q_final_rad, dtype=float))
    rec = record(s.cycle, attempt, oid, det, times.model_copy(update={"pick_s": t_exe}), "nudged",
                  f"{plan.kind} {where}"
                  + ("" if exe.ok and exe.completed else f": {exe.reason or 'not completed'}"), exe=[exe])
    s.picks.append(rec)
    s.emit("pick_result", ok=False, pick=rec)
    return True


def _back_out(s: Session, q: np.ndarray) -> None:
    """From a stop near the pile: the TCP straight up 80 mm, then to the waiting posture (unchecked: the way
    the hand came in)."""
    from common.kinematics import tcp_pose
    from services.cell.nudge import ik_near

    s.clear_stop("backing out of a stopped nudge: straight up, then to the waiting posture")
    s.q_now = tuple(float(x) for x in q)
    T = tcp_pose(q)
    T[2, 3] += 0.08
    q_up = ik_near(T, q)
    qs = [q] + ([q_up] if q_up is not None else []) + [np.asarray(Q_WAIT, dtype=float)]
    dt = [max(1.0, float(np.abs(b - a).max()) / 0.5) for a, b in itertools.pairwise(qs)]
    req = ExecuteRequest(times_s=tuple(float(x) for x in np.concatenate([[0.0], np.cumsum(dt)])),
                         q_rad=np.array(qs, dtype=np.float32), gripper=(GripperEvent(time_s=0.0, command="open"),))
    s.execute("nudge", req)
