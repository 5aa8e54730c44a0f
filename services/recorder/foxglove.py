"""The recorder's Foxglove channels: every sample with a mapping (``common.foxglove``) is mapped on its own
thread, fed by a bounded queue so the bus callback never waits on it, and the Foxglove messages go to the
session's writer beside the binpick ones; the URDF (with visuals) is written first, on /robot_description. A
fleet's cells get channels under their names (``common.foxglove.mapping``)."""

from __future__ import annotations

import logging
import queue
import threading
import time

from common.foxglove import FoxgloveMapper
from services.recorder.writer import McapSessionWriter

__all__ = ["FoxgloveTap"]

log = logging.getLogger(__name__)


class FoxgloveTap:
    """``offer(key, schema_name, payload, log_time_ns)`` from any thread; ``close()`` maps what is queued."""

    def __init__(self, writer: McapSessionWriter, queue_size: int = 20_000, parts: dict[str, dict] | None = None):
        self._writer = writer
        self._mapper = FoxgloveMapper(parts)
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self.dropped = 0
        self.written = 0
        self._put(self._mapper.robot_description(time.time_ns()))
        self._thread = threading.Thread(target=self._run, name="recorder-foxglove", daemon=True)
        self._thread.start()

    def offer(self, key: str, schema_name: str, payload: bytes, log_time_ns: int) -> None:
        if not self._mapper.wants(schema_name):
            return
        try:
            self._queue.put_nowait((key, schema_name, payload, log_time_ns))
        except queue.Full:
            self.dropped += 1

    def _put(self, m) -> None:
        self.written += self._writer.put(m.topic, m.schema.name, m.data, m.log_time_ns)

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            for m in self._mapper.map(*item):
                self._put(m)

    def close(self) -> dict[str, str]:
        """Map what is queued, stop; the counts, for the recording's metadata."""
        self._queue.put(None)
        self._thread.join(timeout=60)
        stats = {"written": str(self.written), "dropped": str(self.dropped), "unmapped": str(self._mapper.failed)}
        log.info("foxglove channels: %s", stats)
        return stats
