"""Cell wiring: ``binpick/cell/run`` runs one session; progress goes out on ``binpick/cell/event``."""

from __future__ import annotations

import logging
from typing import Any

from common.messages.cell import CellEvent, RunReply, RunRequest
from common.messages.sim import JointState
from services.cell.config import CellConfig
from services.cell.loop import run_session

__all__ = ["register"]

log = logging.getLogger(__name__)


def register(bus: Any, cfg: CellConfig) -> None:
    last_q: list[tuple[float, ...]] = []

    def on_joint_state(js: JointState) -> None:
        last_q[:] = [tuple(js.q_rad)]

    bus.subscribe("sim/joint_state", JointState, on_joint_state)

    def emit(ev: CellEvent) -> None:
        bus.publish("cell/event", ev)
        if ev.kind in ("pick_result", "session_end", "service_wait"):
            log.info("%s: %s%s", ev.kind, ev.message, f" {ev.pick.result} {ev.pick.reason}" if ev.pick else "")

    def run(req: RunRequest) -> RunReply:
        return run_session(bus, cfg, req, emit, current_q=lambda: last_q[0] if last_q else None)

    bus.serve("cell/run", RunRequest, run)
