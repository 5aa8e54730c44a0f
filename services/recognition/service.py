"""Wiring: ``binpick/recognition/recognize`` -> ``core.recognize``."""

from __future__ import annotations

import logging

from common.messages.recognition import RecognizeReply, RecognizeRequest
from services.recognition.config import RecognitionConfig
from services.recognition.core import catalogue_specs, prepare, recognize

__all__ = ["KEY", "register"]

KEY = "recognition/recognize"
log = logging.getLogger(__name__)


def register(bus, cfg: RecognitionConfig) -> None:
    """Serve recognition requests on ``bus`` (a ``common.bus.Bus`` or ``common.bus_memory.MemoryBus``); the
    catalogue's models are prepared first, so the first request is not slower than the rest."""
    prepare({**catalogue_specs(cfg.catalogue_path), **cfg.models}, cfg)

    def handle(req: RecognizeRequest) -> RecognizeReply:
        rep = recognize(req, cfg)
        log.info("recognize %s: ok=%s %d detections, %d/%d/%d hypotheses, %.3f s%s", req.request_id, rep.ok,
                 len(rep.detections), rep.counts.tried, rep.counts.converged, rep.counts.under_threshold,
                 rep.timings.total_s, f" ({rep.reason})" if rep.reason else "")
        return rep

    bus.serve(KEY, RecognizeRequest, handle)
