"""A service's bus in a fleet: the same contract as ``common.bus.Bus``, with the keys of a cell's own services
under the cell's name and the calls to the shared planners spread over their pool of workers.

- A cell's processes (its sim and its cell loop) run with ``cell="cell0"``: every key whose first chunk is one
  of ``CELL_LOCAL`` gets the cell's name in front (``sim/execute`` -> ``binpick/cell0/sim/execute``, its taps
  ``binpick/tap/cell0/sim/execute/...``), so the service code is the same as in a single cell.
- A pooled worker runs with ``worker="w0"``: what its service serves on ``<kind>/<verb>`` is served on its own
  key ``<kind>/w0/<verb>`` and on ``<kind>/<verb>`` (one queue, one thread), and it publishes its load
  (``common.pool``).
- A caller with ``pooled=True`` sends ``recognition/*``, ``grasp/*`` and ``path/*`` calls through a
  ``common.pool.WorkerPool``; waiting for ``recognition`` to be alive waits for any of its workers.

One cell alone (the default stack) does not use this wrapper: its keys are those of a single cell.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar

from common.errors import ConfigError
from common.messages.base import Message, Reply, Request
from common.messages.infra import WorkerLoad
from common.pool import POOLED, WorkerPool, load_key, worker_key
from common.rpc import PREFIX, full_key, split_service_key

__all__ = ["CELL_LOCAL", "FleetBus", "FleetRole", "cell_name", "worker_name"]

M = TypeVar("M", bound=Message)
CELL_LOCAL = ("sim", "cell")  # the services each cell of a fleet has its own of


def cell_name(i: int) -> str:
    return f"cell{i}"


def worker_name(i: int) -> str:
    return f"w{i}"


_CHUNK = re.compile(r"^[a-z][a-z0-9_]{0,31}$")


class FleetRole(NamedTuple):
    """A process's place in a fleet, from its environment (``common.supervisor`` sets it):
    ``BINPICK_CELL`` (the cell whose sim or loop it is), ``BINPICK_WORKER`` (its name in its kind's pool),
    ``BINPICK_POOL=1`` (its calls to the planners go through their pools)."""

    cell: str = ""
    worker: str = ""
    pooled: bool = False

    @classmethod
    def from_env(cls, env: dict[str, str]) -> FleetRole:
        cell, worker = env.get("BINPICK_CELL", ""), env.get("BINPICK_WORKER", "")
        for var, v in (("BINPICK_CELL", cell), ("BINPICK_WORKER", worker)):
            if v and not _CHUNK.match(v):
                raise ConfigError(f"{var}='{v}' is not a name (lower-case letters, digits, '_'; e.g. cell0, w1)")
        return cls(cell, worker, env.get("BINPICK_POOL", "") in ("1", "true", "yes"))

    @property
    def in_fleet(self) -> bool:
        return bool(self.cell or self.worker or self.pooled)

    def service_name(self, service: str) -> str:
        """``sim`` of cell0 -> ``cell0/sim``; recognition worker w1 -> ``recognition/w1``; else ``service``."""
        if self.cell and service in CELL_LOCAL:
            return f"{self.cell}/{service}"
        if self.worker and service in POOLED:
            return f"{service}/{self.worker}"
        return service

    def wrap(self, bus: Any) -> Any:
        return FleetBus(bus, self.cell, self.worker, self.pooled) if self.in_fleet else bus


class FleetBus:
    """Wraps a bus (see the module doc); what it does not rewrite it passes on."""

    def __init__(self, bus: Any, cell: str = "", worker: str = "", pooled: bool = False):
        self.inner, self.cell, self.worker, self.pooled = bus, cell, worker, pooled
        self._pools: dict[str, WorkerPool] = {}
        self._lock = threading.Lock()

    def __getattr__(self, name: str) -> Any:  # cfg, name, published, close, wait_subscriber, ...
        return getattr(self.inner, name)

    def __enter__(self) -> FleetBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.inner.close()

    # -- keys ------------------------------------------------------------------------------------------
    def key(self, key: str) -> str:
        """``key`` as it travels: a cell-local service's key under the cell's name."""
        rel = full_key(key)[len(PREFIX):]
        if self.cell and rel.split("/", 1)[0] in CELL_LOCAL:
            return f"{PREFIX}{self.cell}/{rel}"
        return PREFIX + rel

    def _name(self, service: str) -> str:
        return f"{self.cell}/{service}" if self.cell and service in CELL_LOCAL else service

    # -- pub/sub ---------------------------------------------------------------------------------------
    def publish(self, key: str, msg: Message) -> None:
        self.inner.publish(self.key(key), msg)

    def publish_raw(self, key: str, schema_name: str, payload: bytes) -> None:
        self.inner.publish_raw(self.key(key), schema_name, payload)

    def subscribe(self, key: str, cls: type[M], callback: Callable[[M], None]) -> None:
        self.inner.subscribe(self.key(key), cls, callback)

    def subscribe_raw(self, key: str, callback: Callable[[Any], None]) -> None:
        self.inner.subscribe_raw(self.key(key), callback)

    # -- RPC -------------------------------------------------------------------------------------------
    def serve(self, key: str, request_type: type[Request], handler: Callable[[Any], Reply],
              capacity: int = 16) -> None:
        service, verb = split_service_key(full_key(key))
        if not (self.worker and service in POOLED and verb != "config"):
            self.inner.serve(self.key(key), request_type, handler, capacity=capacity)
            return
        load = _LoadSignal(self.inner, service, self.worker)
        self.inner.serve(worker_key(service, self.worker, verb), request_type, handler, capacity=capacity,
                         aliases=(full_key(key),), on_depth=load.update)
        load.update(0)

    def pool(self, service: str) -> WorkerPool:
        """The pool of workers of ``service`` this caller sends to (made at the first use)."""
        with self._lock:
            if service not in self._pools:
                self._pools[service] = WorkerPool(self.inner, service,
                                                  id_prefix=f"{self.cell}-" if self.cell else "")
            return self._pools[service]

    def pools(self) -> dict[str, WorkerPool]:
        with self._lock:
            return dict(self._pools)

    def call(self, key: str, request: Request, reply_type: type[M], timeout_s: float = 10.0) -> M:
        service, verb = split_service_key(full_key(key))
        if self.pooled and service in POOLED and verb != "config":
            return self.pool(service).call(verb, request, reply_type, timeout_s)
        return self.inner.call(self.key(key), request, reply_type, timeout_s)

    def call_raw(self, key: str, payload: bytes, timeout_s: float = 10.0, schema_name: str = "",
                 ) -> tuple[bool, bytes]:
        return self.inner.call_raw(self.key(key), payload, timeout_s, schema_name)

    # -- liveliness ------------------------------------------------------------------------------------
    def announce(self, service: str) -> None:
        self.inner.announce(self._name(service))

    def _satisfied(self, name: str, alive: set[str]) -> bool:
        if self.pooled and name in POOLED:
            return name in alive or any(a.startswith(name + "/") for a in alive)
        return self._name(name) in alive

    def wait_alive(self, names: list[str] | tuple[str, ...], timeout_s: float = 30.0) -> list[str]:
        """Block until every service in ``names`` is alive (a pooled one: any of its workers)."""
        return self.inner.wait_alive(names, timeout_s, satisfied=self._satisfied)


class _LoadSignal:
    """A worker's ``WorkerLoad``: ``update(depth)`` is called when the worker thread takes a request up and
    again when it has answered it (alternately: one thread a key)."""

    def __init__(self, bus: Any, service: str, worker: str):
        self.bus, self.service, self.worker = bus, service, worker
        self.served, self.busy_s, self._since = 0, 0.0, None
        self._lock = threading.Lock()

    def update(self, depth: int) -> None:
        with self._lock:
            now = time.perf_counter()
            if self._since is None:
                if depth > 0:  # taken up
                    self._since = now
            else:  # answered
                self.served += 1
                self.busy_s += now - self._since
                self._since = None
            msg = WorkerLoad(service=self.service, worker=self.worker, depth=depth, served=self.served,
                             busy_s=self.busy_s)
        self.bus.publish(load_key(self.service, self.worker), msg)
