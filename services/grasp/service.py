"""Wiring: ``binpick/grasp/plan`` -> ``core.plan_grasps``."""

from __future__ import annotations

import logging

from common.messages.grasp import GraspReply, GraspRequest
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps

__all__ = ["KEY", "register"]

KEY = "grasp/plan"
log = logging.getLogger(__name__)


def register(bus, cfg: GraspConfig) -> None:
    """Serve grasp requests on ``bus`` (a ``common.bus.Bus`` or ``common.bus_memory.MemoryBus``)."""

    def handle(req: GraspRequest) -> GraspReply:
        rep = plan_grasps(req, cfg)
        log.info("grasp %s on '%s': ok=%s %d grasps of %d candidates (%d unchecked), rejected %s, %.1f ms%s",
                 req.request_id, req.target_id, rep.ok, len(rep.grasps), rep.n_candidates, rep.n_unchecked,
                 rep.rejected, rep.timings.total_s * 1e3, f" ({rep.reason})" if rep.reason else "")
        return rep

    bus.serve(KEY, GraspRequest, handle)
