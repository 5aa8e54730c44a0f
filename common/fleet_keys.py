"""Which cell of a fleet a message belongs to, from its key (and, for a shared worker's tap, its request id).

A fleet records into one MCAP with each cell's keys under its name (``binpick/cell0/...``, and its taps, logs,
configs and liveliness as ``binpick/tap/cell0/...``, ``binpick/log/cell0/...``); the shared workers' taps
(``binpick/tap/recognition/w1/recognize/reply``) carry the calling cell's name in front of the request id
(``cell0-<hex>``, set by ``common.pool``), so a cell's view holds its own scans, detections, grasps and paths
(``binpick view --cell``), and the recorder's Foxglove channels are drawn per cell (``/cell0/scan/front``, ...).
"""

from __future__ import annotations

import json
import re

from common.pool import POOLED
from common.rpc import PREFIX

__all__ = ["cell_of", "in_cell"]

_SCOPED = ("tap", "log", "config", "alive")


_RID = re.compile(rb'"request_id"\s*:\s*"([^"]{0,128})"')


def _request_id(data: bytes) -> str:
    """The payload's request id: looked for near the start first (pydantic writes it first), since a request
    tap can be megabytes of scans."""
    m = _RID.search(data[:512])
    if m:
        return m.group(1).decode("utf-8", "replace")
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


def cell_of(topic: str, data: bytes) -> str:
    """The fleet cell ``topic`` belongs to (``cell0``, ...), or "" for a single cell's keys and what is shared
    (the router, the recorder, the workers' own logs and loads)."""
    if not topic.startswith(PREFIX):
        return ""
    first, _, rest = topic[len(PREFIX):].partition("/")
    if _is_cell(first):
        return first
    if first not in _SCOPED:
        return ""
    head = rest.split("/", 1)[0]
    if _is_cell(head):
        return head
    if first == "tap" and head in POOLED and rest.count("/") >= 3:  # tap/<kind>/<worker>/<verb>/<what>
        cell = _request_id(data).split("-", 1)[0]
        return cell if _is_cell(cell) and "-" in _request_id(data) else ""
    return ""


def _is_cell(chunk: str) -> bool:
    """``cell0`` .. ``cell15``: the names ``common.supervisor`` gives a fleet's cells."""
    return chunk.startswith("cell") and chunk[4:].isdigit()
