"""Reading binpick MCAP recordings, finished or not.

A file whose writer was killed has no summary or footer; ``recover=True`` streams its records and stops at the
first incomplete one, so every flushed chunk is still read.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from common.errors import BinpickError

__all__ = ["RecordedMessage", "RecordingSummary", "iter_messages", "read_summary"]


class RecordedMessage(NamedTuple):
    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def json(self) -> dict:
        return json.loads(self.data)


class RecordingSummary(NamedTuple):
    path: str
    complete: bool
    counts: dict[str, int]
    schemas: dict[str, str]  # topic -> schema name
    start_ns: int
    end_ns: int
    metadata: dict[str, dict[str, str]]

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def _open(path: str | Path):
    p = Path(path)
    if not p.exists():
        raise BinpickError(f"no recording at '{p}'")
    return p.open("rb")


def _stream(path: str | Path) -> Iterator[Schema | Channel | Message | Metadata]:
    """Every record up to the first incomplete one (a crashed writer's tail)."""
    with _open(path) as f:
        it = iter(StreamReader(f, skip_magic=False).records)
        while True:
            try:
                rec = next(it)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, OSError, KeyError, IndexError):  # truncated tail
                return
            yield rec


def is_complete(path: str | Path) -> bool:
    try:
        with _open(path) as f:
            make_reader(f).get_summary()
        return True
    except Exception:
        return False


def iter_messages(path: str | Path, topics: list[str] | None = None, recover: bool | None = None,
                  ) -> Iterator[RecordedMessage]:
    """Messages in log-time order. ``recover=None`` picks the streaming reader only for unfinished files."""
    if recover is None:
        recover = not is_complete(path)
    wanted = set(topics) if topics else None
    if not recover:
        with _open(path) as f:
            for schema, channel, msg in make_reader(f).iter_messages(topics=topics, log_time_order=True):
                yield RecordedMessage(channel.topic, _schema_name(schema, channel), msg.log_time,
                                      msg.publish_time, msg.data)
        return
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    out: list[RecordedMessage] = []
    for rec in _stream(path):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None or (wanted and ch.topic not in wanted):
                continue
            out.append(RecordedMessage(ch.topic, _schema_name(schemas.get(ch.schema_id), ch),
                                       rec.log_time, rec.publish_time, rec.data))
    out.sort(key=lambda m: m.log_time_ns)
    yield from out


def _schema_name(schema: Schema | None, channel: Channel) -> str:
    if schema is not None and schema.name:
        return schema.name
    return channel.metadata.get("schema_name", "")


def read_summary(path: str | Path, recover: bool = False) -> RecordingSummary:
    """Channels, counts, schemas, time span and metadata. Unfinished files need ``recover=True``."""
    complete = is_complete(path)
    if not complete and not recover:
        raise BinpickError(f"'{path}' is not a finished MCAP file (its writer did not finish it); "
                           "read what was flushed with --recover")
    counts: Counter[str] = Counter()
    schemas: dict[str, str] = {}
    metadata: dict[str, dict[str, str]] = {}
    start, end = 0, 0
    if complete:
        with _open(path) as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            stats = summary.statistics
            for cid, ch in summary.channels.items():
                counts[ch.topic] += stats.channel_message_counts.get(cid, 0) if stats else 0
                schemas[ch.topic] = _schema_name(summary.schemas.get(ch.schema_id), ch)
            start, end = (stats.message_start_time, stats.message_end_time) if stats else (0, 0)
            for md in reader.iter_metadata():
                metadata[md.name] = dict(md.metadata)
    else:
        chans: dict[int, Channel] = {}
        sch: dict[int, Schema] = {}
        for rec in _stream(path):
            if isinstance(rec, Schema):
                sch[rec.id] = rec
            elif isinstance(rec, Channel):
                chans[rec.id] = rec
                schemas[rec.topic] = _schema_name(sch.get(rec.schema_id), rec)
            elif isinstance(rec, Message):
                ch = chans.get(rec.channel_id)
                if ch is not None:
                    counts[ch.topic] += 1
                    start = rec.log_time if not start else min(start, rec.log_time)
                    end = max(end, rec.log_time)
            elif isinstance(rec, Metadata):
                metadata[rec.name] = dict(rec.metadata)
    return RecordingSummary(str(path), complete, dict(counts), schemas, start, end, metadata)
