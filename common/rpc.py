"""The transport-independent half of an RPC: decode, validate, run the handler, encode — shared by the Zenoh bus
and the in-memory bus so both keep exactly the same contract.

A request payload becomes either a reply payload or an ``ErrorReply`` naming the problem. Nothing here raises:
a handler that crashes, a payload that is not JSON, one that violates the schema, or one over the size limit
each turn into an error reply, and the service keeps serving.
"""

from __future__ import annotations

import json
import logging
import queue
import traceback
from collections.abc import Callable
from typing import NamedTuple

from pydantic import ValidationError

from common.errors import RemoteError
from common.messages.base import Message, Reply, Request
from common.messages.infra import ErrorReply

__all__ = ["PREFIX", "Outcome", "RawSample", "decode_reply", "full_key", "handle_request", "request_id_of",
           "split_service_key", "tap_keys", "wake_worker"]

log = logging.getLogger(__name__)

PREFIX = "binpick/"


class RawSample:
    """A sample as the recorder needs it (either bus's ``subscribe_raw``): key (namespace stripped), schema
    name, payload bytes, time received [ns]."""

    __slots__ = ("key", "payload", "schema", "stamp_ns")

    def __init__(self, key: str, schema: str, payload: bytes, stamp_ns: int):
        self.key, self.schema, self.payload, self.stamp_ns = key, schema, payload, stamp_ns


def full_key(key: str) -> str:
    """``"sim/scan"`` -> ``"binpick/sim/scan"``; keys already under the prefix are kept."""
    key = key.strip("/")
    return key if key.startswith(PREFIX) or key == PREFIX.rstrip("/") else PREFIX + key


def split_service_key(key: str) -> tuple[str, str]:
    """``"binpick/grasp/plan"`` -> ``("grasp", "plan")``."""
    rel = full_key(key)[len(PREFIX):]
    service, _, verb = rel.partition("/")
    if not service or not verb:
        raise ValueError(f"an RPC key needs '<service>/<verb>', got '{key}'")
    return service, verb


def tap_keys(key: str) -> dict[str, str]:
    """The keys where copies of the requests, replies and error replies of ``key`` are published."""
    service, verb = split_service_key(key)
    base = f"{PREFIX}tap/{service}/{verb}"
    return {"request": f"{base}/request", "reply": f"{base}/reply", "error": f"{base}/error"}


class Outcome(NamedTuple):
    """What the server sends back: ``ok`` with the reply JSON, or an error reply."""

    ok: bool
    payload: bytes
    request: Request | None
    reply: Reply | None
    error: ErrorReply | None


def _error(key: str, kind: str, text: str, request_id: str = "") -> Outcome:
    err = ErrorReply(key=key, kind=kind, error=text, request_id=request_id)
    return Outcome(False, err.model_dump_json().encode(), None, None, err)


def request_id_of(payload: bytes | None) -> str:
    """The ``request_id`` a request's payload carries, to echo in an error reply ("" if none, or not a string
    of at most 128 characters: a request's own limit)."""
    try:
        rid = json.loads(payload).get("request_id", "") if payload is not None else ""
        return rid if isinstance(rid, str) and len(rid) <= 128 else ""
    except (ValueError, AttributeError):
        return ""


def handle_request(
    key: str,
    payload: bytes | None,
    request_type: type[Request],
    handler: Callable[[Request], Reply],
    max_payload_bytes: int,
    on_valid: Callable[[Request], None] | None = None,
) -> Outcome:
    """Validate ``payload`` as ``request_type``, run ``handler`` and encode its reply (or an error reply).
    ``on_valid(request)`` runs between validation and the handler (the request tap, so that a recording shows
    when the work started)."""
    key = full_key(key)
    payload = payload or b""
    if len(payload) > max_payload_bytes:
        return _error(key, "oversized",
                      f"payload of {len(payload)} bytes exceeds the limit of {max_payload_bytes} bytes")
    try:
        request = request_type.model_validate_json(payload)
    except ValidationError as exc:
        kinds = {e["type"] for e in exc.errors()}
        if kinds & {"json_invalid", "json_type"}:
            return _error(key, "malformed", f"payload is not valid JSON: {exc.errors()[0]['msg']}")
        fields = "; ".join(f"{'.'.join(str(p) for p in e['loc']) or '<root>'}: {e['msg']}"
                           for e in exc.errors()[:8])
        return _error(key, "invalid", f"payload is not a valid {request_type.__name__}: {fields}",
                      request_id_of(payload))
    if on_valid is not None:
        on_valid(request)
    try:
        reply = handler(request)
        if not isinstance(reply, Reply):
            raise TypeError(f"handler returned {type(reply).__name__}, not a Reply")
        reply = reply.model_copy(update={"request_id": request.request_id})
        body = reply.model_dump_json().encode()
    except Exception as exc:  # a crash in one request must not take the service down
        log.exception("handler for %s failed", key)
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return _error(key, "handler", f"handler crashed: {tb}", request.request_id)
    return Outcome(True, body, request, reply, None)


def decode_reply(key: str, ok: bool, payload: bytes, reply_type: type[Message]) -> Message:
    """Turn what came back into the reply model, or raise ``RemoteError`` for an error reply."""
    if not ok:
        try:
            err = ErrorReply.model_validate_json(payload)
            raise RemoteError(key, err.kind, err.error)
        except ValidationError:
            raise RemoteError(key, "unknown", payload.decode(errors="replace")[:500]) from None
    return reply_type.model_validate_json(payload)


def wake_worker(q: queue.Queue) -> None:
    """Tell a worker to stop: its queue may be full, so make room for the ``None`` it waits for."""
    while True:
        try:
            q.put_nowait(None)
            return
        except queue.Full:
            try:
                q.get_nowait()
            except queue.Empty:
                pass
