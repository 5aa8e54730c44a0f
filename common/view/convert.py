"""Convert a recording into a Rerun recording. Each message type has one mapping function, registered with
``@mapper("binpick.<Model>")``; messages are timed from their own stamps on the ``time`` timeline.
``RerunMapper`` draws samples on any recording stream: the offline conversion and the live view share it.

A mapping function is ``fn(rec, msg, ctx)``: ``rec`` the ``rr.RecordingStream``, ``msg`` the validated
pydantic message, ``ctx`` a ``ViewContext`` (the topic, and state shared between mappings such as the last
scene cloud). Messages with no mapping are counted, not drawn.
"""

from __future__ import annotations

import importlib
import logging
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import rerun as rr

from common.fleet_keys import in_cell
from common.messages import REGISTRY
from common.parts.lookup import recording_parts
from common.recording import is_complete, iter_messages, read_summary

__all__ = ["MAPPERS", "ConvertStats", "RerunMapper", "ViewContext", "convert", "mapper", "rrd_entities"]

log = logging.getLogger(__name__)
MAPPERS: dict[str, Callable[[rr.RecordingStream, Any, ViewContext], None]] = {}
_MAPPING_MODULES = ("common.view.map_infra", "common.view.map_sim", "common.view.map_recognition",
                    "common.view.map_grasp", "common.view.map_path", "common.view.map_cell")


def mapper(schema_name: str):
    """Register the mapping function of one message type."""
    def deco(fn):
        MAPPERS[schema_name] = fn
        return fn
    return deco


class ViewContext:
    """What mappings share while one recording is converted."""

    def __init__(self) -> None:
        self.topic = ""
        self.stamp_ns = 0
        self.state: dict[str, Any] = {}
        self.moments: list[tuple[str, int]] = []

    def mark(self, label: str) -> None:
        """Note this message's time as worth a snapshot (``binpick view --png``)."""
        self.moments.append((f"{len(self.moments):02d}_{label}", self.stamp_ns))


class ConvertStats(NamedTuple):
    path: str
    messages: int
    drawn: Counter
    skipped: Counter
    failed: Counter
    moments: list[tuple[str, int]]  # (label, stamp [ns]) worth a snapshot, as the mappings marked them


def _load_mappings() -> None:
    for mod in _MAPPING_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise


class RerunMapper:
    """Draws binpick samples on one Rerun recording stream (a file, a viewer or a server): the mapping the
    offline conversion and the live view (``binpick view --live``) share."""

    def __init__(self, rec: rr.RecordingStream, parts: dict[str, dict] | None = None) -> None:
        """``parts``: model id -> spec of the parts the stream names (a recording's ``binpick.parts``
        metadata); the specs recognition requests carry are added as they come."""
        _load_mappings()
        self.rec = rec
        self.ctx = ViewContext()
        self.ctx.state["models"] = dict(parts or {})
        self.messages = 0
        self.drawn, self.skipped, self.failed = Counter(), Counter(), Counter()
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def draw(self, topic: str, schema_name: str, data: bytes, publish_time_ns: int) -> bool:
        """Draw one sample, timed by its own stamp on the ``time`` timeline; False if it has no mapping or
        could not be drawn (counted)."""
        self.messages += 1
        fn, cls = MAPPERS.get(schema_name), REGISTRY.get(schema_name)
        if fn is None or cls is None:
            self.skipped[schema_name or topic] += 1
            return False
        try:
            msg = cls.model_validate_json(data)
        except ValueError:
            self.failed[schema_name] += 1
            return False
        self.ctx.topic = topic
        self.ctx.stamp_ns = getattr(msg, "stamp_ns", 0) or publish_time_ns
        self.rec.set_time("time", timestamp=np.datetime64(self.ctx.stamp_ns, "ns"))
        try:
            fn(self.rec, msg, self.ctx)
        except Exception:
            log.exception("could not draw %s on %s", schema_name, topic)
            self.failed[schema_name] += 1
            return False
        self.drawn[schema_name] += 1
        return True


def convert(mcap_path: str | Path, rrd_path: str | Path | None = None, recover: bool | None = None,
            progress: Callable[[int], None] | None = None, cell: str = "") -> ConvertStats:
    """Write ``rrd_path`` (default: beside the MCAP) with the blueprint; returns what was drawn. ``cell``: only
    that cell of a fleet's recording (``common.fleet_keys``)."""
    from common.view.blueprint import blueprint

    mcap_path = Path(mcap_path)
    rrd_path = Path(rrd_path) if rrd_path else mcap_path.with_suffix(".rrd")
    rrd_path.parent.mkdir(parents=True, exist_ok=True)  # an unwritable place fails here, as an OSError naming it
    rec = rr.RecordingStream("binpick", recording_id=mcap_path.stem)
    rec.save(str(rrd_path), default_blueprint=blueprint())
    parts = recording_parts(read_summary(mcap_path, recover=not is_complete(mcap_path)).metadata)
    view = RerunMapper(rec, parts)
    for m in iter_messages(mcap_path, recover=recover):
        if cell and not in_cell(cell, m.topic, m.data):
            continue
        view.draw(m.topic, m.schema_name, m.data, m.publish_time_ns)
        if progress and view.messages % 200 == 0:
            progress(view.messages)
    rec.flush()
    rec.disconnect()
    return ConvertStats(str(rrd_path), view.messages, view.drawn, view.skipped, view.failed, view.ctx.moments)


def rrd_entities(rrd_path: str | Path) -> set[str]:
    """Entity paths stored in an ``.rrd`` (via ``rerun rrd stats``), for tests and reports."""
    import re
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("rerun")
    out = subprocess.run([str(exe) if exe.exists() else "rerun", "rrd", "stats", str(rrd_path)],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    section = out.split("Num chunks per entity", 1)[-1]
    return set(re.findall(r"^(/[^:\s]*):\s*\d+", section, flags=re.M))
