"""A running stack's traffic as one stream for a live viewer: every ``binpick/**`` sample and every liveliness
change (as the ``binpick.LivelinessChange`` the recorder writes), handed to ``sink(topic, schema_name, payload,
log_time_ns)`` on one worker thread. A bounded queue sits between the bus's callbacks and the sink, so a slow
viewer never holds up the bus; what does not fit is counted as dropped."""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple

from common.messages import wire_name
from common.messages.infra import LivelinessChange

__all__ = ["LiveFeed", "LiveStats"]

log = logging.getLogger(__name__)
Sink = Callable[[str, str, bytes, int], Any]


class LiveStats(NamedTuple):
    received: int
    delivered: int
    dropped: int  # the queue was full
    failed: int  # the sink raised


class LiveFeed:
    """Subscribes ``bus`` to ``keys`` and liveliness on construction; ``close()`` delivers what is queued."""

    def __init__(self, bus: Any, sink: Sink, keys: str = "binpick/**", queue_size: int = 50_000):
        self._sink = sink
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._received = self._delivered = self._dropped = self._failed = 0
        self._thread = threading.Thread(target=self._run, name="live-feed", daemon=True)
        self._thread.start()
        bus.subscribe_raw(keys, lambda s: self._offer(s.key, s.schema, s.payload, s.stamp_ns))
        bus.on_liveliness(self._on_alive, history=True)

    def _on_alive(self, service: str, alive: bool) -> None:
        msg = LivelinessChange(service=service, alive=alive)
        self._offer(f"binpick/alive/{service}", wire_name(LivelinessChange), msg.model_dump_json().encode(),
                    time.time_ns())

    def _offer(self, topic: str, schema_name: str, payload: bytes, log_time_ns: int) -> None:
        self._received += 1
        try:
            self._queue.put_nowait((topic, schema_name, payload, log_time_ns))
        except queue.Full:
            self._dropped += 1

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            try:
                self._sink(*item)
                self._delivered += 1
            except Exception:
                log.exception("the live view could not take %s on %s", item[1], item[0])
                self._failed += 1

    def stats(self) -> LiveStats:
        return LiveStats(self._received, self._delivered, self._dropped, self._failed)

    def close(self, timeout_s: float = 60.0) -> LiveStats:
        """Deliver what is queued (bounded by ``timeout_s``), stop the worker; the counts."""
        self._queue.put(None)
        self._thread.join(timeout_s)
        return self.stats()
