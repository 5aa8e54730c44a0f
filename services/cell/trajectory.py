"""Split a planned pick-and-place trajectory at the end of the lift (pure): the cell executes the pick, checks
the object is held and lifted, and only then the place."""

from __future__ import annotations

import numpy as np

from common.messages.path import PathReply
from common.messages.sim import ExecuteRequest, GripperEvent

__all__ = ["split_at_lift"]


def _part(times: np.ndarray, q: np.ndarray, events: list[GripperEvent], t0: float, t1: float,
          target: str | None) -> ExecuteRequest:
    keep = (times >= t0 - 1e-9) & (times <= t1 + 1e-9)
    t = times[keep] - t0
    # copies keep every field of the event (the opening width among them), only shifted in time
    ev = tuple(e.model_copy(update={"time_s": max(e.time_s - t0, 0.0)})
               for e in events if t0 - 1e-9 <= e.time_s <= t1 + 1e-9)
    return ExecuteRequest(times_s=tuple(float(x) for x in t), q_rad=q[keep], gripper=ev, target=target)


def split_at_lift(plan: PathReply, target: str | None = None) -> tuple[ExecuteRequest, ExecuteRequest]:
    """(pick: start -> end of ``lift``, place: end of ``lift`` -> end), each starting at time 0."""
    times = np.asarray(plan.times_s, dtype=float)
    q = np.asarray(plan.q_rad, dtype=np.float32)
    lift = [s for s in plan.segments if s.name == "lift"]
    if not lift:
        raise ValueError("the plan has no 'lift' segment to split at")
    t_lift = lift[-1].t_end_s
    events = list(plan.gripper)
    pick = _part(times, q, events, 0.0, t_lift, target)
    place = _part(times, q, events, t_lift, float(times[-1]), target)
    return pick, place
