"""A thin typed MCAP writer for bus traffic: one channel per key, the pydantic JSON schema of each message as the
channel schema (``jsonschema``), ``json`` message encoding, zstd chunks. One writer thread fed by a bounded
queue; chunks are flushed at least every ``flush_s`` so a SIGKILL loses at most that much (STYLE 11).

Channels of other schemas (Foxglove's, ``common.foxglove``) are written with the schema record and message
encoding given for them in ``schemas``; ``attachments`` (e.g. the robot's URDF) are written at the start."""

from __future__ import annotations

import json
import logging
import queue
import re
import threading
import time
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

from mcap.writer import CompressionType, Writer

from common.messages import REGISTRY

__all__ = ["McapSessionWriter", "WriterStats"]

log = logging.getLogger(__name__)
_STAMP = re.compile(rb'^\{"stamp_ns":(\d{1,20})')


class WriterStats(NamedTuple):
    written: int
    dropped: int
    channels: int
    queued: int


class McapSessionWriter:
    """Write samples to one MCAP file from any thread; ``close()`` finishes the file.

    ``put(key, schema_name, payload, log_time_ns)`` never blocks: when the queue is full the sample is dropped
    and counted (``stats().dropped``).
    """

    def __init__(self, out: str | Path | BinaryIO, metadata: dict[str, dict[str, str]] | None = None,
                 queue_size: int = 200_000, flush_s: float = 1.0, chunk_size: int = 1 << 20,
                 schemas: dict[str, Any] | None = None, attachments: list[tuple[str, str, bytes]] | None = None):
        self._own = not hasattr(out, "write")
        self._stream: BinaryIO = open(out, "wb") if self._own else out
        self.path = None if not self._own else Path(out)
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="binpick")
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(name, data)
        now = time.time_ns()
        for name, media_type, data in attachments or ():
            self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)
        # schema name -> record (``.encoding``, ``.data``, ``.message_encoding``: a common.foxglove.SchemaSpec)
        self._foreign = dict(schemas or {})
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._flush_s = flush_s
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._written = 0
        self._dropped = 0
        self._late_metadata: list[tuple[str, dict[str, str]]] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._closed = False
        self._thread.start()

    def put(self, key: str, schema_name: str, payload: bytes, log_time_ns: int | None = None) -> bool:
        """Queue one sample; returns False (and counts a drop) if the queue is full or closed."""
        if self._closed:
            self._dropped += 1
            if not key.endswith("/recorder"):  # its own log would come back here: no loop
                log.warning("a sample on %s came after the file closed: dropped", key)
            return False
        try:
            self._queue.put_nowait((key, schema_name, payload, log_time_ns or time.time_ns()))
            return True
        except queue.Full:
            with self._lock:
                self._dropped += 1
            return False

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Metadata written at close (configs that arrive while recording)."""
        self._late_metadata.append((name, {k: str(v) for k, v in data.items()}))

    def stats(self) -> WriterStats:
        return WriterStats(self._written, self._dropped, len(self._channels), self._queue.qsize())

    def _schema_id(self, schema_name: str) -> int:
        sid = self._schemas.get(schema_name)
        if sid is None:
            cls = REGISTRY.get(schema_name)
            foreign = self._foreign.get(schema_name)
            if foreign is not None:
                sid = self._writer.register_schema(schema_name, encoding=foreign.encoding, data=foreign.data)
            elif cls is None:
                sid = 0  # not one of ours: a schema-less JSON channel
            else:
                data = json.dumps(cls.model_json_schema()).encode()
                sid = self._writer.register_schema(schema_name, encoding="jsonschema", data=data)
            self._schemas[schema_name] = sid
        return sid

    def _channel_id(self, key: str, schema_name: str) -> int:
        ck = f"{key}\0{schema_name}"
        cid = self._channels.get(ck)
        if cid is None:
            foreign = self._foreign.get(schema_name)
            encoding = foreign.message_encoding if foreign is not None else "json"
            cid = self._writer.register_channel(topic=key, message_encoding=encoding,
                                                schema_id=self._schema_id(schema_name),
                                                metadata={"schema_name": schema_name})
            self._channels[ck] = cid
        return cid

    def _write(self, item: tuple[str, str, bytes, int]) -> None:
        key, schema_name, payload, log_time = item
        cid = self._channel_id(key, schema_name)
        m = _STAMP.match(payload[:40])
        publish_time = int(m.group(1)) if m else log_time
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        self._writer.add_message(channel_id=cid, log_time=log_time, data=payload,
                                 publish_time=publish_time, sequence=seq)
        self._written += 1

    def _run(self) -> None:
        last_flush = time.monotonic()
        pending = False
        while True:
            try:
                item = self._queue.get(timeout=self._flush_s / 4)
            except queue.Empty:
                item = None
            if item is _STOP:
                break
            if item is not None:
                try:
                    self._write(item)
                    pending = True
                except Exception:
                    log.exception("could not write a sample on %s", item[0])
                    with self._lock:
                        self._dropped += 1
            if pending and time.monotonic() - last_flush >= self._flush_s:
                self._writer.flush()  # bounds what a crash can lose
                last_flush, pending = time.monotonic(), False

    def close(self) -> WriterStats:
        """Drain the queue, write late metadata and statistics, finish the file."""
        if self._closed:
            return self.stats()
        self._closed = True
        self._queue.put(_STOP)
        self._thread.join()
        for name, data in self._late_metadata:
            self._writer.add_metadata(name, data)
        self._writer.add_metadata("recorder_stats", {"written": str(self._written),
                                                     "dropped": str(self._dropped)})
        self._writer.finish()
        if self._own:
            self._stream.close()
        return self.stats()

    def __enter__(self) -> McapSessionWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_STOP = ("", "", b"", 0)
