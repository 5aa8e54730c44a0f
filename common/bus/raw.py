"""A raw Zenoh session as any local process could open one (``common.bus``: the only package that imports
zenoh), for the security tests and benches that show what the router lets through."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import zenoh

from common.bus.session import ALIVE_PREFIX
from common.bus_config import check_endpoint
from common.errors import BusError
from common.rpc import full_key

__all__ = ["RawSession"]


class RawSession:
    """A Zenoh session as any local process could open one: the given user and password or none, no binpick
    contract, no checks of its own. What it may do is what the router's access control lets through; the
    security tests use it to show each denial (``tests/test_security_acl.py``)."""

    def __init__(self, endpoint: str, namespace: str = "", user: str | None = None, password: str | None = None,
                 ca_file: str | None = None, connect_timeout_ms: int = 3000):
        check_endpoint(endpoint)
        zc = zenoh.Config()
        zc.insert_json5("mode", json.dumps("client"))
        zc.insert_json5("scouting/multicast/enabled", "false")
        zc.insert_json5("connect/endpoints", json.dumps([endpoint]))
        zc.insert_json5("connect/timeout_ms", str(connect_timeout_ms))
        if namespace:
            zc.insert_json5("namespace", json.dumps(namespace))
        if user is not None:
            zc.insert_json5("transport/auth/usrpwd", json.dumps({"user": user, "password": password or ""}))
        if ca_file:
            zc.insert_json5("transport/link/tls", json.dumps({"root_ca_certificate": ca_file}))
        try:
            self._s = zenoh.open(zc)
        except zenoh.ZError as exc:
            raise BusError(f"cannot open a session on {endpoint} as {user or 'nobody'}: {exc}") from exc
        self._keep: list[Any] = []

    def put(self, key: str, payload: bytes, schema: str = "") -> None:
        enc = zenoh.Encoding.APPLICATION_JSON.with_schema(schema) if schema else zenoh.Encoding.APPLICATION_JSON
        self._s.put(full_key(key), payload, encoding=enc, congestion_control=zenoh.CongestionControl.BLOCK)

    def get(self, key: str, payload: bytes = b"{}", timeout_s: float = 1.0) -> list[tuple[bool, bytes]]:
        """Every reply as (ok, payload) ([] when nothing answered, e.g. denied)."""
        return [(r.ok is not None, (r.ok or r.err).payload.to_bytes())
                for r in self._s.get(full_key(key), payload=payload, timeout=timeout_s)]

    def flood(self, key: str, payload: bytes, n: int, timeout_s: float = 30.0) -> list[list[tuple[bool, bytes]]]:
        """Send ``n`` queries at once (none waits for another), then collect every one's replies."""
        k = full_key(key)
        handles = [self._s.get(k, payload=payload, timeout=timeout_s) for _ in range(n)]
        return [[(r.ok is not None, (r.ok or r.err).payload.to_bytes()) for r in h] for h in handles]

    def serve(self, key: str, payload: bytes) -> None:
        """Declare a queryable on ``key`` answering ``payload`` to everything (a forger)."""
        k = full_key(key)
        self._keep.append(self._s.declare_queryable(k, lambda q: q.reply(k, payload)))

    def token(self, key: str) -> None:
        self._keep.append(self._s.liveliness().declare_token(full_key(key)))

    def subscribe(self, key: str, callback: Callable[[str, bytes], None]) -> None:
        self._keep.append(self._s.declare_subscriber(
            full_key(key), lambda s: callback(str(s.key_expr), s.payload.to_bytes())))

    def alive(self, timeout_s: float = 1.0) -> list[str]:
        return sorted(str(r.ok.key_expr).rsplit("alive/", 1)[-1]
                      for r in self._s.liveliness().get(ALIVE_PREFIX + "**", timeout=timeout_s) if r.ok)

    def close(self) -> None:
        self._s.close()

    def __enter__(self) -> RawSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
