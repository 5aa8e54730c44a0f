"""``register(bus, cfg)``: serve ``binpick/path/plan`` (wiring only; the planning is ``core.plan_path``)."""

from __future__ import annotations

import logging
from typing import Any

from common.messages.path import PathReply, PathRequest
from services.path.config import PathConfig
from services.path.core import plan_path
from services.path.inputs import default_catalogue

__all__ = ["KEY", "register"]

KEY = "path/plan"
log = logging.getLogger(__name__)


def register(bus: Any, cfg: PathConfig) -> None:
    """Serve path planning on ``KEY``; the catalogue is loaded once here, not per request."""
    catalogue = default_catalogue(cfg.catalogue_file)

    def handle(req: PathRequest) -> PathReply:
        reply = plan_path(req, cfg, catalogue)
        log.info("plan %s: ok=%s planner=%s cost=%.2f rad in %.1f ms%s", req.request_id, reply.ok,
                 reply.planner or "-", reply.total_cost_rad, reply.timings.total_s * 1e3,
                 "" if reply.ok else f" ({reply.reason})")
        return reply

    bus.serve(KEY, PathRequest, handle)
