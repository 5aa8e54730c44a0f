"""The Zenoh bus's session (``common.bus``: the only package that imports zenoh).

``serve`` / ``call`` carry pydantic JSON with the model's name in the encoding; every request, reply and error
reply is copied to ``binpick/tap/<service>/<verb>/{request,reply,error}`` so the recorder sees RPC traffic
(a subscriber never sees queries). ``publish`` / ``subscribe`` carry typed streams; ``announce`` /
``wait_alive`` use liveliness tokens ``binpick/alive/<service>``.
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

from common.bus.zenoh_config import zenoh_config
from common.bus_config import BusConfig
from common.errors import BusError, CallTimeout
from common.messages import REGISTRY, wire_name
from common.messages.base import Message, Reply, Request
from common.messages.infra import ErrorReply
from common.rpc import PREFIX, decode_reply, full_key, handle_request, split_service_key, tap_keys

__all__ = ["ALIVE_PREFIX", "Bus", "RawSample", "schema_class"]

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)
ALIVE_PREFIX = PREFIX + "alive/"
_BLOCK = zenoh.CongestionControl.BLOCK
_DROP = zenoh.CongestionControl.DROP


def _wake(q: queue.Queue) -> None:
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


def _request_id_of(query: zenoh.Query) -> str:
    try:
        rid = json.loads(query.payload.to_bytes()).get("request_id", "") if query.payload is not None else ""
        return rid if isinstance(rid, str) and len(rid) <= 128 else ""
    except (ValueError, AttributeError):
        return ""


class RawSample:
    """A sample as the recorder needs it: key (namespace stripped), schema name, payload bytes, time."""

    __slots__ = ("key", "payload", "schema", "stamp_ns")

    def __init__(self, key: str, schema: str, payload: bytes, stamp_ns: int):
        self.key, self.schema, self.payload, self.stamp_ns = key, schema, payload, stamp_ns


def _encoding(cls: type[Message]) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_JSON.with_schema(wire_name(cls))


def _schema_of(encoding: zenoh.Encoding) -> str:
    _, _, schema = str(encoding).partition(";")
    return schema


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
        self._publishers: dict[tuple[str, str], zenoh.Publisher] = {}  # (key, schema): a key may carry several
        self._queriers: dict[tuple[str, float], zenoh.Querier] = {}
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
    def _publisher(self, key: str, cls: type[Message]) -> zenoh.Publisher:
        ck = (key, cls.__name__)
        with self._lock:
            pub = self._publishers.get(ck)
            if pub is None:
                pub = self._session.declare_publisher(key, encoding=_encoding(cls), congestion_control=_BLOCK)
                self._publishers[ck] = pub
                self._keep.append(pub)
            return pub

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
        pub = self._publisher(full_key(key), cls)
        deadline = time.monotonic() + timeout_s
        while not pub.matching_status.matching:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def publish(self, key: str, msg: Message) -> None:
        """Publish a typed message on ``key`` (relative keys get the ``binpick/`` prefix)."""
        key = full_key(key)
        self._publisher(key, type(msg)).put(msg.model_dump_json().encode())
        self._count(key)

    def _put_raw(self, key: str, cls: type[Message], payload: bytes) -> None:
        self._publisher(key, cls).put(payload)
        self._count(key)

    def publish_raw(self, key: str, schema_name: str, payload: bytes) -> None:
        """Publish recorded bytes as they were (replay); the schema name goes into the encoding."""
        key = full_key(key)
        ck = (key, "raw:" + schema_name)
        with self._lock:
            pub = self._publishers.get(ck)
            if pub is None:
                enc = zenoh.Encoding.APPLICATION_JSON.with_schema(schema_name) if schema_name else \
                    zenoh.Encoding.APPLICATION_JSON
                pub = self._session.declare_publisher(key, encoding=enc, congestion_control=_BLOCK)
                self._publishers[ck] = pub
                self._keep.append(pub)
        pub.put(payload)
        self._count(key)

    def subscribe(self, key: str, cls: type[M], callback: Callable[[M], None]) -> None:
        """Call ``callback(message)`` for each valid sample on ``key`` (wildcards allowed)."""
        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            try:
                msg = cls.model_validate_json(sample.payload.to_bytes())
            except Exception as exc:
                log.warning("dropped an invalid %s on %s: %s", cls.__name__, sample.key_expr, exc)
                return
            callback(msg)

        self._keep.append(self._session.declare_subscriber(full_key(key), on_sample))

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
                payload = query.payload.to_bytes() if query.payload is not None else b""
                out = handle_request(key, payload, request_type, handler, self.cfg.max_payload_bytes,
                                     on_valid=lambda _r, p=payload: self._put_raw(taps["request"], request_type, p))
                try:
                    if out.ok:
                        query.reply(key, out.payload, encoding=_encoding(type(out.reply)))
                    else:
                        query.reply_err(out.payload, encoding=_encoding(type(out.error)))
                    query.drop()
                    if out.ok:
                        self._put_raw(taps["reply"], type(out.reply), out.payload)
                    else:
                        self._put_raw(taps["error"], type(out.error), out.payload)
                except Exception:
                    if not self._closing.is_set():
                        log.exception("could not answer a query on %s", key)
                if on_depth is not None:
                    on_depth(work_queue.qsize())

        t = threading.Thread(target=work, name=f"serve:{key}", daemon=True)
        t.start()
        self._threads.append(t)
        self._stops.append(lambda: _wake(work_queue))

    def _busy(self, query: zenoh.Query, key: str, tap: str, capacity: int) -> None:
        """The immediate answer to a query that found its key's queue full (runs on zenoh's callback thread:
        nothing here may block)."""
        err = ErrorReply(key=key, kind="busy", error=f"{key} is busy: {capacity} requests are waiting; "
                         "try again later", request_id=_request_id_of(query))
        body = err.model_dump_json().encode()
        try:
            query.reply_err(body, encoding=_encoding(ErrorReply))
            query.drop()
            self._session.put(tap, body, encoding=_encoding(ErrorReply), congestion_control=_DROP)
            self._count(tap)
        except Exception:  # the caller is gone, or the session closing
            pass

    def _querier(self, key: str, timeout_s: float) -> zenoh.Querier:
        with self._lock:
            q = self._queriers.get((key, timeout_s))
            if q is None:
                q = self._session.declare_querier(key, timeout=timeout_s, congestion_control=_BLOCK,
                                                  target=zenoh.QueryTarget.BEST_MATCHING)
                self._queriers[(key, timeout_s)] = q
                self._keep.append(q)
            return q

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
        while not q.matching_status.matching:  # a get right after a queryable appears can go unanswered
            if time.monotonic() > deadline:
                raise CallTimeout(key, timeout_s, self.alive(timeout_s=0.5))
            time.sleep(0.002)
        remaining = max(deadline - time.monotonic(), 0.05)
        enc = zenoh.Encoding.APPLICATION_JSON.with_schema(schema_name) if schema_name else \
            zenoh.Encoding.APPLICATION_JSON
        for reply in q.get(payload=payload, encoding=enc):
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
        names = set()
        for reply in self._session.liveliness().get(ALIVE_PREFIX + "**", timeout=timeout_s):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr).rsplit("alive/", 1)[-1])
        return sorted(names)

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


def schema_class(name: str) -> type[Message] | None:
    """The message class for a wire schema name, if it is one of ours."""
    return REGISTRY.get(name)
