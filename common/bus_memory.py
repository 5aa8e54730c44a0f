"""An in-process bus with the contract of ``common.bus.Bus``: every message makes the JSON round trip, handler
crashes and bad payloads become error replies, taps are published. For fast unit tests of services
(STYLE 12: a drop-in fake transport)."""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

from common.errors import BusError, CallTimeout
from common.messages import wire_name
from common.messages.base import Message, Reply, Request
from common.rpc import RawSample, decode_reply, full_key, handle_request, split_service_key, tap_keys

__all__ = ["MemoryBus", "key_matches"]

M = TypeVar("M", bound=Message)


def key_matches(expr: str, key: str) -> bool:
    """Zenoh-style key expression match: ``*`` is one chunk, ``**`` any number of chunks."""
    parts = []
    for chunk in expr.split("/"):
        parts.append("(?:[^/]+(?:/[^/]+)*)?" if chunk == "**" else "[^/]+" if chunk == "*" else re.escape(chunk))
    pattern = "/".join(parts).replace("/(?:[^/]+(?:/[^/]+)*)?", "(?:/[^/]+)*")
    return re.fullmatch(pattern, key) is not None


class MemoryBus:
    """Same methods as ``Bus``; all instances made with the same ``hub`` dict see each other."""

    def __init__(self, hub: dict | None = None, name: str = "memory", max_payload_bytes: int = 64 * 2**20):
        self.name, self.max_payload_bytes = name, max_payload_bytes
        self._hub = hub if hub is not None else {}
        self._hub.setdefault("queryables", {})
        self._hub.setdefault("subs", [])
        self._hub.setdefault("alive", {})
        self._hub.setdefault("live_subs", [])
        self._hub.setdefault("lock", threading.RLock())
        self._mine: list[str] = []

    @property
    def hub(self) -> dict:
        return self._hub

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for service in self._mine:
            self._set_alive(service, False)
        self._mine.clear()

    # -- pub/sub -----------------------------------------------------------------------------------------
    def _deliver(self, key: str, schema: str, payload: bytes) -> None:
        for expr, cb in list(self._hub["subs"]):
            if key_matches(expr, key):
                cb(RawSample(key, schema, payload, time.time_ns()))

    def publish(self, key: str, msg: Message) -> None:
        self._deliver(full_key(key), wire_name(type(msg)), msg.model_dump_json().encode())

    def subscribe(self, key: str, cls: type[M], callback: Callable[[M], None]) -> None:
        def on(sample: RawSample) -> None:
            try:
                msg = cls.model_validate_json(sample.payload)
            except Exception:
                return
            callback(msg)
        self._hub["subs"].append((full_key(key), on))

    def subscribe_raw(self, key: str, callback: Callable[[Any], None]) -> None:
        self._hub["subs"].append((full_key(key), callback))

    # -- RPC ---------------------------------------------------------------------------------------------
    def serve(self, key: str, request_type: type[Request], handler: Callable[[Any], Reply],
              capacity: int = 64, aliases: tuple[str, ...] = (),
              on_depth: Callable[[int], None] | None = None) -> None:
        key = full_key(key)
        split_service_key(key)
        lock = threading.Lock()
        for k in (key, *(full_key(a) for a in aliases)):
            self._hub["queryables"][k] = (request_type, handler, lock, self.max_payload_bytes, key, on_depth)

    def call(self, key: str, request: Request, reply_type: type[M], timeout_s: float = 10.0) -> M:
        ok, payload = self.call_raw(key, request.model_dump_json().encode(), timeout_s)
        return decode_reply(full_key(key), ok, payload, reply_type)

    def publish_raw(self, key: str, schema_name: str, payload: bytes) -> None:
        self._deliver(full_key(key), schema_name, payload)

    def call_raw(self, key: str, payload: bytes, timeout_s: float = 10.0, schema_name: str = "",
                 ) -> tuple[bool, bytes]:
        """Send raw bytes; returns (ok, reply bytes), not ok meaning an error reply (same as ``Bus``)."""
        key = full_key(key)
        entry = self._hub["queryables"].get(key)
        if entry is None:
            raise CallTimeout(key, timeout_s, self.alive())
        request_type, handler, lock, limit, key, on_depth = entry
        taps = tap_keys(key)
        with lock:  # one request at a time per service, as the Zenoh worker thread does
            if on_depth is not None:
                on_depth(1)
            out = handle_request(key, payload, request_type, handler, limit, on_valid=lambda _r: self._deliver(
                taps["request"], wire_name(request_type), payload))
            if on_depth is not None:
                on_depth(0)
        if out.ok:
            self._deliver(taps["reply"], wire_name(type(out.reply)), out.payload)
        else:
            self._deliver(taps["error"], wire_name(type(out.error)), out.payload)
        return out.ok, out.payload

    # -- liveliness --------------------------------------------------------------------------------------
    def _set_alive(self, service: str, alive: bool) -> None:
        with self._hub["lock"]:
            if alive:
                self._hub["alive"][service] = self.name
            else:
                self._hub["alive"].pop(service, None)
        for cb in list(self._hub["live_subs"]):
            cb(service, alive)

    def announce(self, service: str) -> None:
        self._mine.append(service)
        self._set_alive(service, True)

    def alive(self, timeout_s: float = 1.0) -> list[str]:
        return sorted(self._hub["alive"])

    def wait_alive(self, names: list[str] | tuple[str, ...], timeout_s: float = 30.0,
                   satisfied: Callable[[str, set[str]], bool] | None = None) -> list[str]:
        alive = set(self.alive())
        missing = sorted(n for n in names if not (satisfied(n, alive) if satisfied else n in alive))
        if missing:
            raise BusError(f"services not alive: {', '.join(missing)}; alive: {', '.join(self.alive()) or 'none'}")
        return self.alive()

    def on_liveliness(self, callback: Callable[[str, bool], None], history: bool = True) -> None:
        if history:
            for service in self.alive():
                callback(service, True)
        self._hub["live_subs"].append(callback)
