"""A pool of workers of one kind (recognition, grasp or path) shared by the cells of a fleet, and how a caller
spreads its requests over them.

Each worker ``w`` of kind ``S`` answers on its own key ``binpick/S/w/<verb>`` (and on ``binpick/S/<verb>``,
where Zenoh picks one matching queryable for callers that know no pool), holds the liveliness token
``binpick/alive/S/w`` and publishes a ``WorkerLoad`` on ``binpick/S/w/load`` whenever it takes up or answers a
request. A caller sends each request to the live worker with the least load (requests waiting or in hand), ties
broken at random, and counts what it just sent until that worker's next load sample says otherwise (so a burst
from one caller does not all land on the worker that looked idle).

A worker that dies with a request in hand: its session ends, the router finalises the query, so the caller's
get ends without a reply at once (measured: within the kill, not the timeout); its token vanishes, and the
caller sends the same request to the next least loaded worker. The workers' cores are pure (a reply depends only
on the request), so sending again is safe. A ``busy`` error reply (the worker's queue full) also moves on to the
next worker. When no worker is left the call waits for one to appear, within its timeout.
"""

from __future__ import annotations

import logging
import random
import threading
import time
from typing import Any, TypeVar

from common.errors import CallTimeout, RemoteError
from common.messages.base import Message, Request, new_request_id
from common.messages.infra import WorkerLoad

__all__ = ["POOLED", "WorkerPool", "load_key", "worker_key"]

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)
POOLED = ("recognition", "grasp", "path")  # the stateless services a fleet's cells share


def worker_key(service: str, worker: str, verb: str) -> str:
    """``("grasp", "w1", "plan")`` -> ``"grasp/w1/plan"``: one worker's own key."""
    return f"{service}/{worker}/{verb}"


def load_key(service: str, worker: str) -> str:
    return f"{service}/{worker}/load"


class WorkerPool:
    """The live workers of ``service`` as one caller sees them (liveliness and load samples)."""

    def __init__(self, bus: Any, service: str, rng: random.Random | None = None, id_prefix: str = ""):
        self.bus, self.service, self.id_prefix = bus, service, id_prefix
        self._rng = rng or random.Random()
        self._cond = threading.Condition()
        self._live: set[str] = set()
        self._load: dict[str, int] = {}
        self.sent: dict[str, int] = {}  # requests this caller sent to each worker
        self.resent = 0  # requests sent again after a worker died or was busy
        bus.subscribe(f"{service}/*/load", WorkerLoad, self._on_load)
        bus.on_liveliness(self._on_alive, history=True)

    def _on_alive(self, name: str, alive: bool) -> None:
        kind, _, worker = name.partition("/")
        if kind != self.service or not worker or "/" in worker:
            return
        with self._cond:
            if alive:
                self._live.add(worker)
                self._load.setdefault(worker, 0)
            else:
                self._live.discard(worker)
                self._load.pop(worker, None)
            self._cond.notify_all()

    def _on_load(self, msg: WorkerLoad) -> None:
        with self._cond:
            if msg.worker in self._live:
                self._load[msg.worker] = msg.depth

    def workers(self) -> dict[str, int]:
        """Live workers and their load as last seen."""
        with self._cond:
            return {w: self._load.get(w, 0) for w in sorted(self._live)}

    def _choose(self, exclude: set[str], deadline: float) -> str | None:
        """The least loaded live worker not in ``exclude`` (waiting for one up to ``deadline``)."""
        with self._cond:
            while True:
                free = [w for w in self._live if w not in exclude]
                if free:
                    least = min(self._load.get(w, 0) for w in free)
                    w = self._rng.choice(sorted(x for x in free if self._load.get(x, 0) == least))
                    self._load[w] = self._load.get(w, 0) + 1  # until its next load sample
                    self.sent[w] = self.sent.get(w, 0) + 1
                    return w
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.5))

    def _named(self, request: Request) -> Request:
        """The request with the caller's prefix on its id (``cell0-...``): a recording tells which cell a
        worker's request came from by it (``binpick view --cell``)."""
        if not self.id_prefix or request.request_id.startswith(self.id_prefix):
            return request
        return request.model_copy(update={"request_id": self.id_prefix + request.request_id})

    def call(self, verb: str, request: Request, reply_type: type[M], timeout_s: float) -> M:
        """Send ``request`` to the least loaded worker; on its death (no reply) or ``busy``, to the next.
        ``CallTimeout`` when no worker answered within ``timeout_s`` (each attempt gets the time left)."""
        deadline = time.monotonic() + timeout_s
        request = self._named(request)
        tried: set[str] = set()
        last: Exception | None = None
        while True:
            worker = self._choose(tried, deadline)
            if worker is None:
                if last is not None:
                    raise last
                raise CallTimeout(f"binpick/{self.service}/*/{verb}", timeout_s, self.bus.alive(timeout_s=0.5))
            left = max(deadline - time.monotonic(), 0.1)
            try:
                return self.bus.call(worker_key(self.service, worker, verb), request, reply_type,
                                     timeout_s=_bucket(left))
            except CallTimeout as exc:
                log.warning("%s/%s gave no reply (%s); sending to another worker", self.service, worker, exc)
                last = exc
            except RemoteError as exc:
                if exc.kind != "busy":
                    raise
                last = exc
            tried.add(worker)
            if time.monotonic() >= deadline:
                raise last
            self.resent += 1
            request = self._named(request.model_copy(update={"request_id": new_request_id()}))
            with self._cond:  # every live worker tried: try them again (one may have come back or freed up)
                if self._live <= tried:
                    tried.clear()


def _bucket(seconds: float) -> float:
    """The time left rounded down to a few values: the bus keeps one querier per (key, timeout)."""
    for b in (300.0, 120.0, 60.0, 30.0, 10.0, 5.0, 2.0, 1.0):
        if seconds >= b:
            return b
    return 0.5
