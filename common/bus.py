"""The Zenoh bus, the only module that imports zenoh.

``Bus``: ``serve`` / ``call`` carry pydantic JSON with the model's name in the encoding; every request, reply and
error reply is copied to ``binpick/tap/<service>/<verb>/{request,reply,error}`` so the recorder sees RPC traffic
(a subscriber never sees queries). ``publish`` / ``subscribe`` carry typed streams; ``announce`` /
``wait_alive`` use liveliness tokens ``binpick/alive/<service>``. A session's configuration is built by
``common.zenoh_settings`` (pure) and applied here. ``RawSession``: a bare session, for showing what the
router lets through.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import zenoh

from common.bus_config import BusConfig
from common.errors import BusError, CallTimeout
from common.messages import wire_name
from common.messages.base import Message, Reply, Request
from common.messages.infra import ErrorReply
from common.rpc import (
    PREFIX,
    RawSample,
    decode_reply,
    full_key,
    handle_request,
    request_id_of,
    split_service_key,
    tap_keys,
    wake_worker,
)
from common.zenoh_settings import Settings, raw_settings, session_settings

__all__ = ["ALIVE_PREFIX", "Bus", "RawSession", "inspect_zenoh_config", "zenoh_config"]

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)
ALIVE_PREFIX = PREFIX + "alive/"
_BLOCK = zenoh.CongestionControl.BLOCK
_DROP = zenoh.CongestionControl.DROP


def _json(schema_name: str) -> zenoh.Encoding:
    """JSON with the schema name, if any, in the encoding."""
    return zenoh.Encoding.APPLICATION_JSON.with_schema(schema_name) if schema_name else zenoh.Encoding.APPLICATION_JSON


def _matched(entity: zenoh.Publisher | zenoh.Querier, deadline: float, poll_s: float) -> bool:
    """Wait until something matches ``entity`` (a subscriber its publisher, a queryable its querier), until
    ``deadline`` (``time.monotonic``); whether it did."""
    while not entity.matching_status.matching:
        if time.monotonic() > deadline:
            return False
        time.sleep(poll_s)
    return True


def _payload(query: zenoh.Query) -> bytes | None:
    return query.payload.to_bytes() if query.payload is not None else None


def _schema_of(encoding: zenoh.Encoding) -> str:
    return str(encoding).partition(";")[2]  # "application/json;<schema>"


class Bus:
    """A Zenoh session with binpick's contract. Use as a context manager or call ``close()``."""

    def __init__(self, cfg: BusConfig, name: str = "client"):
        self.cfg, self.name = cfg, name
        try:
            self._session = zenoh.open(zenoh_config(cfg))
        except zenoh.ZError as exc:
            who = f" as '{cfg.identity}'" if cfg.identity else ""
            raise BusError(f"cannot join the bus as {cfg.mode}{who} (connect {list(cfg.connect)}, listen "
                           f"{list(cfg.listen)}): {exc}. Is the router running (`binpick up`), and were the "
                           f"credentials in {cfg.security_dir} rotated since it started?") from exc
        self._lock = threading.Lock()
        # publishers by (key, schema name): a key may carry several; queriers by (key, timeout)
        self._declared: dict[tuple, zenoh.Publisher | zenoh.Querier] = {}
        self._keep: list[Any] = []  # declared entities live as long as the bus
        self._threads: list[threading.Thread] = []
        self._stops: list[Callable[[], None]] = []
        self._closing = threading.Event()
        self._published: dict[str, int] = {}  # key -> samples put (the lossless-shutdown count)

    # -- lifecycle ---------------------------------------------------------------------------------------
    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._closing.is_set():
            return
        self._closing.set()
        for ent in reversed(self._keep):
            try:
                ent.undeclare()
            except Exception:  # already gone with the session
                pass
        for stop in self._stops:
            stop()
        self._session.close()
        for t in self._threads:
            t.join(timeout=2.0)

    # -- pub/sub -----------------------------------------------------------------------------------------
    def _declare(self, ck: tuple, make: Callable[[], Any]) -> Any:
        """The entity declared once under ``ck`` (``make()`` the first time), kept as long as the bus."""
        with self._lock:
            if ck not in self._declared:
                self._declared[ck] = make()
                self._keep.append(self._declared[ck])
            return self._declared[ck]

    def _publisher(self, key: str, schema_name: str) -> zenoh.Publisher:
        return self._declare(("publisher", key, schema_name), lambda: self._session.declare_publisher(
            key, encoding=_json(schema_name), congestion_control=_BLOCK))

    def _count(self, key: str) -> None:
        with self._lock:
            self._published[key] = self._published.get(key, 0) + 1

    def published(self) -> dict[str, int]:
        """Samples this bus has put so far, by key (namespace not included, as the recorder stores keys)."""
        with self._lock:
            return dict(self._published)

    def wait_subscriber(self, key: str, cls: type[Message], timeout_s: float) -> bool:
        """Block until some subscriber matches ``key`` (e.g. the recorder's ``binpick/**``), at most
        ``timeout_s``; whether one does."""
        return _matched(self._publisher(full_key(key), wire_name(cls)), time.monotonic() + timeout_s, 0.01)

    def publish(self, key: str, msg: Message) -> None:
        """Publish a typed message on ``key`` (relative keys get the ``binpick/`` prefix)."""
        self._put(full_key(key), wire_name(type(msg)), msg.model_dump_json().encode())

    def publish_raw(self, key: str, schema_name: str, payload: bytes) -> None:
        """Publish recorded bytes as they were (replay); the schema name goes into the encoding."""
        self._put(full_key(key), schema_name, payload)

    def _put(self, key: str, schema_name: str, payload: bytes) -> None:
        self._publisher(key, schema_name).put(payload)
        self._count(key)

    def subscribe(self, key: str, cls: type[M], callback: Callable[[M], None]) -> None:
        """Call ``callback(message)`` for each valid sample on ``key`` (wildcards allowed)."""
        def on_sample(sample: RawSample) -> None:
            try:
                msg = cls.model_validate_json(sample.payload)
            except Exception as exc:
                log.warning("dropped an invalid %s on %s: %s", cls.__name__, sample.key, exc)
                return
            callback(msg)

        self.subscribe_raw(key, on_sample)

    def subscribe_raw(self, key: str, callback: Callable[[RawSample], None]) -> None:
        """Every put on ``key`` as bytes with the schema name from its encoding (the recorder's view)."""
        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                callback(RawSample(str(sample.key_expr), _schema_of(sample.encoding),
                                   sample.payload.to_bytes(), time.time_ns()))

        self._keep.append(self._session.declare_subscriber(full_key(key), on_sample))

    # -- RPC ---------------------------------------------------------------------------------------------
    def serve(self, key: str, request_type: type[Request], handler: Callable[[Any], Reply],
              capacity: int = 16, aliases: tuple[str, ...] = (),
              on_depth: Callable[[int], None] | None = None) -> None:
        """Answer queries on ``key`` one at a time in a worker thread of its own; taps every request and reply.

        Back-pressure: at most ``capacity`` queries wait for the worker. Zenoh's callback only queues a query
        (it never blocks, so a flood on one key does not hold up the session's other keys); when the queue is
        full the caller gets an immediate ``busy`` error reply (tapped, dropped rather than blocking if the
        network is congested). ``aliases``: more keys feeding the same queue (a pooled worker's own key and its
        kind's); ``on_depth(n)``: called from the worker thread with the requests waiting or in hand whenever
        it takes one up or answers one (a pooled worker's load signal)."""
        key = full_key(key)
        split_service_key(key)
        taps = tap_keys(key)
        work_queue: queue.Queue = queue.Queue(maxsize=capacity)
        request_schema = wire_name(request_type)

        def on_query(query: zenoh.Query) -> None:
            try:
                work_queue.put_nowait(query)
            except queue.Full:
                self._busy(query, key, taps["error"], capacity)

        for k in (key, *(full_key(a) for a in aliases)):
            self._keep.append(self._session.declare_queryable(k, on_query))

        def work() -> None:
            while True:
                query = work_queue.get()
                if query is None:
                    return
                if on_depth is not None:
                    on_depth(work_queue.qsize() + 1)
                payload = _payload(query) or b""
                out = handle_request(key, payload, request_type, handler, self.cfg.max_payload_bytes,
                                     on_valid=lambda _r, p=payload: self._put(taps["request"], request_schema, p))
                schema = wire_name(type(out.reply if out.ok else out.error))
                try:
                    if out.ok:
                        query.reply(key, out.payload, encoding=_json(schema))
                    else:
                        query.reply_err(out.payload, encoding=_json(schema))
                    query.drop()
                    self._put(taps["reply" if out.ok else "error"], schema, out.payload)
                except Exception:
                    if not self._closing.is_set():
                        log.exception("could not answer a query on %s", key)
                if on_depth is not None:
                    on_depth(work_queue.qsize())

        t = threading.Thread(target=work, name=f"serve:{key}", daemon=True)
        t.start()
        self._threads.append(t)
        self._stops.append(lambda: wake_worker(work_queue))

    def _busy(self, query: zenoh.Query, key: str, tap: str, capacity: int) -> None:
        """The immediate answer to a query that found its key's queue full (runs on zenoh's callback thread:
        nothing here may block)."""
        err = ErrorReply(key=key, kind="busy", error=f"{key} is busy: {capacity} requests are waiting; "
                         "try again later", request_id=request_id_of(_payload(query)))
        body = err.model_dump_json().encode()
        try:
            query.reply_err(body, encoding=_json(wire_name(ErrorReply)))
            query.drop()
            self._session.put(tap, body, encoding=_json(wire_name(ErrorReply)), congestion_control=_DROP)
            self._count(tap)
        except Exception:  # the caller is gone, or the session closing
            pass

    def _querier(self, key: str, timeout_s: float) -> zenoh.Querier:
        return self._declare(("querier", key, timeout_s), lambda: self._session.declare_querier(
            key, timeout=timeout_s, congestion_control=_BLOCK, target=zenoh.QueryTarget.BEST_MATCHING))

    def call(self, key: str, request: Request, reply_type: type[M], timeout_s: float = 10.0) -> M:
        """Send ``request`` and return the reply; ``CallTimeout`` names the key and the live services;
        an error reply raises ``RemoteError``."""
        ok, payload = self.call_raw(key, request.model_dump_json().encode(), timeout_s,
                                    schema_name=wire_name(type(request)))
        return decode_reply(full_key(key), ok, payload, reply_type)

    def call_raw(self, key: str, payload: bytes, timeout_s: float = 10.0, schema_name: str = "",
                 ) -> tuple[bool, bytes]:
        """Send raw bytes; returns (ok, reply bytes) where not ok means an error reply. For replay and for
        contract tests of malformed payloads."""
        key = full_key(key)
        deadline = time.monotonic() + timeout_s
        q = self._querier(key, timeout_s)
        if not _matched(q, deadline, 0.002):  # a get right after a queryable appears can go unanswered
            raise CallTimeout(key, timeout_s, self.alive(timeout_s=0.5))
        remaining = max(deadline - time.monotonic(), 0.05)
        for reply in q.get(payload=payload, encoding=_json(schema_name)):
            if reply.ok is not None:
                return True, reply.ok.payload.to_bytes()
            return False, reply.err.payload.to_bytes()
        raise CallTimeout(key, remaining, self.alive(timeout_s=0.5))

    # -- liveliness --------------------------------------------------------------------------------------
    def announce(self, service: str) -> None:
        """Declare ``binpick/alive/<service>``; it vanishes when this session ends."""
        self._keep.append(self._session.liveliness().declare_token(ALIVE_PREFIX + service))

    def alive(self, timeout_s: float = 1.0) -> list[str]:
        """The services whose liveliness tokens are present now."""
        return _alive(self._session, timeout_s)

    def wait_alive(self, names: list[str] | tuple[str, ...], timeout_s: float = 30.0,
                   satisfied: Callable[[str, set[str]], bool] | None = None) -> list[str]:
        """Block until every service in ``names`` is alive (``satisfied(name, alive)``, default: its token is
        there); raise ``BusError`` listing the missing ones."""
        deadline = time.monotonic() + timeout_s
        while True:
            alive = self.alive(timeout_s=min(1.0, max(timeout_s, 0.1)))
            missing = sorted(n for n in names if not (satisfied(n, set(alive)) if satisfied else n in alive))
            if not missing:
                return alive
            if time.monotonic() > deadline:
                raise BusError(f"services not alive after {timeout_s:g} s: {', '.join(missing)}; "
                               f"alive: {', '.join(alive) or 'none'}")
            time.sleep(0.05)

    def on_liveliness(self, callback: Callable[[str, bool], None], history: bool = True) -> None:
        """``callback(service, alive)`` whenever a token appears or vanishes."""
        def on_sample(sample: zenoh.Sample) -> None:
            service = str(sample.key_expr).rsplit("alive/", 1)[-1]
            callback(service, sample.kind == zenoh.SampleKind.PUT)

        self._keep.append(self._session.liveliness().declare_subscriber(
            ALIVE_PREFIX + "**", on_sample, history=history))


def _config(settings: Settings, base: zenoh.Config | None = None) -> zenoh.Config:
    zc = base if base is not None else zenoh.Config()
    for key, value in settings:
        zc.insert_json5(key, value)
    return zc


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    """The Zenoh config for ``cfg``: its JSON5 base file, then ``common.zenoh_settings.session_settings``."""
    try:
        base = zenoh.Config.from_file(str(cfg.base_file()))
    except Exception as exc:
        raise BusError(f"cannot read Zenoh config '{cfg.base_file()}': {exc}") from exc
    info = _inspect(base) if cfg.keep_file_endpoints else None
    return _config(session_settings(cfg, info["listen"] + info["connect"] if info else None), base)


def inspect_zenoh_config(path: str) -> dict[str, Any]:
    """Multicast flag and every endpoint of a JSON5 Zenoh config file (for the loopback-only test)."""
    return _inspect(zenoh.Config.from_file(path))


def _inspect(zc: zenoh.Config) -> dict[str, Any]:

    def endpoints(section: str) -> list[str]:
        v = json.loads(zc.get_json(f"{section}/endpoints"))
        return [e for vals in v.values() for e in vals] if isinstance(v, dict) else list(v)

    return {"multicast": json.loads(zc.get_json("scouting/multicast/enabled")),
            "mode": json.loads(zc.get_json("mode")),
            "listen": endpoints("listen") if json.loads(zc.get_json("mode")) != "client" else [],
            "connect": endpoints("connect")}


class RawSession:
    """A Zenoh session as any local process could open one: the given user and password or none, no binpick
    contract, no checks of its own. What it may do is what the router's access control lets through; the
    security tests use it to show each denial (``tests/test_security_acl.py``)."""

    def __init__(self, endpoint: str, namespace: str = "", user: str | None = None, password: str | None = None,
                 ca_file: str | None = None, connect_timeout_ms: int = 3000):
        zc = _config(raw_settings(endpoint, namespace, user, password, ca_file, connect_timeout_ms))
        try:
            self._s = zenoh.open(zc)
        except zenoh.ZError as exc:
            raise BusError(f"cannot open a session on {endpoint} as {user or 'nobody'}: {exc}") from exc
        self._keep: list[Any] = []

    def put(self, key: str, payload: bytes, schema: str = "") -> None:
        self._s.put(full_key(key), payload, encoding=_json(schema), congestion_control=_BLOCK)

    def get(self, key: str, payload: bytes = b"{}", timeout_s: float = 1.0) -> list[tuple[bool, bytes]]:
        """Every reply as (ok, payload) ([] when nothing answered, e.g. denied)."""
        return _replies(self._s.get(full_key(key), payload=payload, timeout=timeout_s))

    def flood(self, key: str, payload: bytes, n: int, timeout_s: float = 30.0) -> list[list[tuple[bool, bytes]]]:
        """Send ``n`` queries at once (none waits for another), then collect every one's replies."""
        k = full_key(key)
        handles = [self._s.get(k, payload=payload, timeout=timeout_s) for _ in range(n)]
        return [_replies(h) for h in handles]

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
        return _alive(self._s, timeout_s)

    def close(self) -> None:
        self._s.close()

    def __enter__(self) -> RawSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _alive(session: zenoh.Session, timeout_s: float) -> list[str]:
    """The services whose liveliness tokens ``binpick/alive/<service>`` are present now."""
    return sorted({str(r.ok.key_expr).rsplit("alive/", 1)[-1]
                   for r in session.liveliness().get(ALIVE_PREFIX + "**", timeout=timeout_s) if r.ok is not None})


def _replies(handle) -> list[tuple[bool, bytes]]:
    return [(r.ok is not None, (r.ok or r.err).payload.to_bytes()) for r in handle]
