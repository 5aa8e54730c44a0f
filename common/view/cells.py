"""One cell of a fleet's recording: which messages are the cell's.

A fleet records into one MCAP with each cell's keys under its name (``binpick/cell0/...``, and its taps, logs,
configs and liveliness as ``binpick/tap/cell0/...``, ``binpick/log/cell0/...``); the shared workers' taps
(``binpick/tap/recognition/w1/recognize/reply``) carry the calling cell's name in front of the request id
(``cell0-<hex>``, set by ``common.pool``), so a cell's view holds its own scans, detections, grasps and paths.
"""

from __future__ import annotations

import json

from common.pool import POOLED
from common.rpc import PREFIX

__all__ = ["in_cell"]

_SCOPED = ("tap", "log", "config", "alive")


def _request_id(data: bytes) -> str:
    try:
        rid = json.loads(data).get("request_id", "")
    except (ValueError, AttributeError):
        return ""
    return rid if isinstance(rid, str) else ""


def in_cell(cell: str, topic: str, data: bytes) -> bool:
    """Whether the message on ``topic`` (payload ``data``) belongs to ``cell``; every message when ``cell`` is
    empty (a single cell's recording)."""
    if not cell:
        return True
    if not topic.startswith(PREFIX):
        return False
    first, _, rest = topic[len(PREFIX):].partition("/")
    if first == cell:
        return True
    if first not in _SCOPED:
        return False
    if rest.startswith(cell + "/"):
        return True
    return first == "tap" and rest.split("/", 1)[0] in POOLED and _request_id(data).startswith(cell + "-")
