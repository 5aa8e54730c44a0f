"""Replay a recording: republish it on the bus, or re-drive one live service with the requests it got and diff
its replies against the recorded ones — the debugging loop: change a service, re-run it on recorded inputs.

Fields that are wall-clock by nature are left out of the diff: ``stamp_ns`` and anything under a key that
names a timing (``timings``, ``*_wall_ms``, ``elapsed*``). Everything else must match exactly.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from common.recording import RecordedMessage, iter_messages

__all__ = ["DriveResult", "diff_json", "drive_service", "recorded_calls", "republish"]

IGNORED = re.compile(r"^(stamp_ns|timings?|.*_wall_(ms|s)|elapsed.*)$")


def diff_json(recorded: Any, live: Any, path: str = "", ignore: re.Pattern = IGNORED,
              tol: float = 0.0) -> list[str]:
    """Paths where ``live`` differs from ``recorded`` (``a.b[3].c: 1 -> 2``); [] when identical."""
    if isinstance(recorded, dict) and isinstance(live, dict):
        out = []
        for k in sorted(set(recorded) | set(live)):
            if ignore.match(k):
                continue
            p = f"{path}.{k}" if path else k
            if k not in live:
                out.append(f"{p}: missing in the live reply")
            elif k not in recorded:
                out.append(f"{p}: new in the live reply")
            else:
                out.extend(diff_json(recorded[k], live[k], p, ignore, tol))
        return out
    if isinstance(recorded, list) and isinstance(live, list):
        if len(recorded) != len(live):
            return [f"{path}: length {len(recorded)} -> {len(live)}"]
        return [d for i, (a, b) in enumerate(zip(recorded, live, strict=True))
                for d in diff_json(a, b, f"{path}[{i}]", ignore, tol)]
    if isinstance(recorded, float) and isinstance(live, float | int) and tol > 0:
        return [] if abs(recorded - live) <= tol else [f"{path}: {recorded!r} -> {live!r}"]
    if recorded != live:
        a, b = (repr(x) if len(repr(x)) < 80 else repr(x)[:77] + "..." for x in (recorded, live))
        return [f"{path}: {a} -> {b}"]
    return []


class RecordedCall(NamedTuple):
    verb: str
    request: RecordedMessage
    reply: RecordedMessage | None  # the recorded reply or error reply
    error: bool


def recorded_calls(path: str | Path, service: str, verbs: tuple[str, ...] | None = None) -> list[RecordedCall]:
    """Requests ``service`` got, each with the reply (or error reply) it gave, in order. ``verbs=None``: every
    verb but ``config`` (which answers with the process's own pid and argv, not behaviour)."""
    prefix = f"binpick/tap/{service}/"
    requests: list[tuple[str, RecordedMessage]] = []
    replies: dict[str, tuple[RecordedMessage, bool]] = {}
    for m in iter_messages(path):
        if not m.topic.startswith(prefix):
            continue
        verb, _, kind = m.topic[len(prefix):].rpartition("/")
        verb = verb.rsplit("/", 1)[-1]  # a pooled worker's tap (``recognition/w0/recognize``): its kind's verb
        if (verbs is None and verb == "config") or (verbs is not None and verb not in verbs):
            continue
        rid = json.loads(m.data).get("request_id", "")
        if kind == "request":
            requests.append((verb, m))
        elif kind in ("reply", "error") and rid:
            replies[rid] = (m, kind == "error")
    out = []
    for verb, req in requests:
        rid = json.loads(req.data).get("request_id", "")
        rep, err = replies.get(rid, (None, False))
        out.append(RecordedCall(verb, req, rep, err))
    return out


class DriveResult(NamedTuple):
    verb: str
    request_id: str
    identical: bool
    differences: list[str]
    recorded_ms: float  # recorded request tap -> reply tap: the service's time then
    live_ms: float


def drive_service(bus: Any, path: str | Path, service: str, timeout_s: float = 60.0,
                  progress: Callable[[int, int], None] | None = None, verbs: tuple[str, ...] | None = None,
                  ) -> Iterator[DriveResult]:
    """Send each recorded request of ``service`` to the live one; yield how its reply compares."""
    calls = recorded_calls(path, service, verbs)
    for i, c in enumerate(calls):
        t0 = time.perf_counter()
        ok, payload = bus.call_raw(f"{service}/{c.verb}", c.request.data, timeout_s,
                                   schema_name=c.request.schema_name)
        live_ms = (time.perf_counter() - t0) * 1e3
        rid = json.loads(c.request.data).get("request_id", "")
        if c.reply is None:
            diffs = ["no recorded reply to compare with"]
        elif ok == c.error:
            diffs = [f"recorded {'an error reply' if c.error else 'a reply'}, live gave "
                     f"{'a reply' if ok else 'an error reply'}"]
        else:
            diffs = diff_json(json.loads(c.reply.data), json.loads(payload))
        rec_ms = (c.reply.log_time_ns - c.request.log_time_ns) / 1e6 if c.reply else float("nan")
        if progress:
            progress(i + 1, len(calls))
        yield DriveResult(c.verb, rid, not diffs, diffs, rec_ms, live_ms)


def republish(bus: Any, path: str | Path, speed: float = 1.0, keys: str | None = None,
              progress: Callable[[int], None] | None = None) -> int:
    """Publish the recording's bus messages (``binpick/...``) on their keys with their recorded spacing /
    ``speed`` (``speed <= 0``: as fast as possible). Returns the number published."""
    pattern = re.compile(keys) if keys else None
    n, t_start, first = 0, time.monotonic(), None
    for m in iter_messages(path):
        if not m.topic.startswith("binpick/"):  # derived channels (Foxglove's) are not bus traffic
            continue
        if pattern and not pattern.search(m.topic):
            continue
        if first is None:
            first = m.log_time_ns
        if speed > 0:
            due = t_start + (m.log_time_ns - first) / 1e9 / speed
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        bus.publish_raw(m.topic, m.schema_name, m.data)
        n += 1
        if progress and n % 500 == 0:
            progress(n)
    return n
