"""Split a planned pick-and-place trajectory (pure): the cell executes the pick (to the end of the close), checks
the object is held, then the transfer (the lift and ``to_place``, one blended motion), checks it is still held
and was lifted, and only then the release (open, retreat, back to waiting). Each part starts and ends at rest
(at a gripper dwell or the end): the planner blends the corners inside a motion, and a cut inside one would
leave the arm moving where the hardware's limits check assumes rest."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.messages.base import Pose
from common.messages.path import PathReply
from common.messages.sim import ExecuteRequest, GripperEvent

__all__ = ["PickPlace", "from_here", "part_phases", "split_pick_place", "with_target"]


def _part(times: np.ndarray, q: np.ndarray, events: list[GripperEvent], t0: float, t1: float,
          target: str | None, target_pose: Pose | None = None, events_at_end: bool = True) -> ExecuteRequest:
    keep = (times >= t0 - 1e-9) & (times <= t1 + 1e-9)
    t = times[keep] - t0
    # copies keep every field of the event (the opening width among them), only shifted in time; an event at
    # t1 belongs to this part unless ``events_at_end`` is False (then to the next one, which starts there)
    end = t1 + 1e-9 if events_at_end else t1 - 1e-9
    ev = tuple(e.model_copy(update={"time_s": max(e.time_s - t0, 0.0)})
               for e in events if t0 - 1e-9 <= e.time_s <= end)
    return ExecuteRequest(times_s=tuple(float(x) for x in t), q_rad=q[keep], gripper=ev, target=target,
                          target_pose=target_pose)


def _segment_end(plan: PathReply, name: str) -> float:
    seg = [s for s in plan.segments if s.name == name]
    if not seg:
        raise ValueError(f"the plan has no '{name}' segment to split at")
    return seg[-1].t_end_s


class PickPlace(NamedTuple):
    """The three parts, each starting at time 0. ``transfer`` and ``release`` have no target yet: the cell
    names the object the pick reported held (``with_target``)."""

    pick: ExecuteRequest
    transfer: ExecuteRequest
    release: ExecuteRequest


def split_pick_place(plan: PathReply, target_pose: Pose | None = None) -> PickPlace:
    """pick: start -> end of ``close`` (``target_pose``: the detected pose of the object to pick, so the
    hardware can tell touching it from touching others); transfer: the lift and ``to_place`` (the arm over
    the drop-off, the object still held); release: -> the end (open, retreat, to waiting)."""
    times = np.asarray(plan.times_s, dtype=float)
    q = np.asarray(plan.q_rad, dtype=np.float32)
    t_close, t_place = _segment_end(plan, "close"), _segment_end(plan, "to_place")
    events = list(plan.gripper)
    return PickPlace(_part(times, q, events, 0.0, t_close, None, target_pose),
                     _part(times, q, events, t_close, t_place, None, events_at_end=False),
                     _part(times, q, events, t_place, float(times[-1]), None))


def from_here(req: ExecuteRequest, q_now: np.ndarray | None, accel_rad_s2: float = 0.5) -> ExecuteRequest:
    """The request starting where the arm is: a pick that a contact stopped short of its end (seed 11 in the
    Euro box: a finger jammed on a neighbour, 0.073 rad off) is backed off through the rest of its plan
    after a smooth rest-to-rest move (a cosine, ``accel_rad_s2`` at most) from ``q_now`` to the plan's
    first waypoint; the hardware would refuse a start over its tolerance and leave the hand in the pile."""
    q = np.asarray(req.q_rad, dtype=float)
    if q_now is None or not len(q) or np.shape(q_now) != q.shape[1:]:
        return req
    off = float(np.abs(q[0] - q_now).max())
    if off < 1e-3:
        return req
    dur = max(0.2, float(np.pi * np.sqrt(off / (2 * accel_rad_s2))))  # peak acceleration off pi^2 / 2T^2
    s = np.linspace(0.0, 1.0, 11)[:-1]
    lead = q_now + np.outer((1 - np.cos(np.pi * s)) / 2, q[0] - q_now)
    times = tuple(float(t) for t in s * dur) + tuple(float(t) + dur for t in req.times_s)
    gripper = tuple(e.model_copy(update={"time_s": e.time_s + dur}) for e in req.gripper)
    return req.model_copy(update={"times_s": times, "q_rad": np.vstack([lead, q]).astype(np.float32),
                                  "gripper": gripper})


def with_target(req: ExecuteRequest, target: str | None) -> ExecuteRequest:
    """The request with ``target`` named (the object the hardware reported, e.g. the one held)."""
    return req.model_copy(update={"target": target})


def part_phases(plan: PathReply) -> tuple[list[tuple[str, float]], ...]:
    """The robot-time phases of the pick, transfer and release parts [(phase, planned s)] (the cycle clock's
    division, ``services.cell.cycle``): approach (to the pre-grasp and along the approach), close; lift,
    transfer; release (the opening), return (retreat and back)."""
    end = {s.name: s.t_end_s for s in plan.segments}
    t_close, t_place = end.get("close", 0.0), end.get("to_place", 0.0)
    return ([("approach", end.get("approach", 0.0)), ("close", t_close - end.get("approach", 0.0))],
            [("lift", end.get("lift", t_close) - t_close), ("transfer", t_place - end.get("lift", t_close))],
            [("release", end.get("open", t_place) - t_place), ("return", 0.0)])
