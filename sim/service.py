"""Wiring of the sim onto the bus: RPC ``sim/reset``, ``sim/scan``, ``sim/execute``, ``sim/render``,
``sim/clear_stop`` (the router lets only the cell call reset, execute and clear_stop, and any sim key); streams
``sim/joint_state`` (during motion, every ``joint_state_period_s`` of physics time) and ``sim/truth`` (object
poses whenever they change; for evaluation and viewing only)."""

from __future__ import annotations

import logging

from common.messages.sim import ClearStopRequest, ExecuteRequest, RenderRequest, ResetRequest, ScanRequest
from sim.config import SimConfig
from sim.core import SimCore

__all__ = ["register"]

log = logging.getLogger(__name__)


def register(bus, cfg: SimConfig) -> SimCore:
    """Build the core (loads the start scene, publishes its truth) and serve its RPCs on ``bus``."""
    core = SimCore(cfg, on_joint_state=lambda m: bus.publish("sim/joint_state", m),
                   on_truth=lambda m: bus.publish("sim/truth", m))
    # one physical world: its requests run one at a time, so a deep queue would only be a long wait; four
    # waiting is more than the cell ever sends, and a flood gets "busy" at once
    bus.serve("sim/reset", ResetRequest, core.reset, capacity=4)
    bus.serve("sim/scan", ScanRequest, core.scan, capacity=4)
    bus.serve("sim/execute", ExecuteRequest, core.execute, capacity=4)
    bus.serve("sim/render", RenderRequest, core.render, capacity=4)
    bus.serve("sim/clear_stop", ClearStopRequest, core.clear_stop)
    core.publish_state()
    log.info("sim serving: %d objects in scene '%s', viewpoints %s", len(core.world.object_names),
             core.world.scene.name, ", ".join(core.scanner.viewpoints))
    return core
