"""The shared worker pool through the real bus: requests go to the least loaded live worker, and a request whose
worker dies mid-way is answered by another."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

from common.fleet_bus import FleetBus
from common.messages.base import Reply
from common.messages.infra import StatusRequest
from conftest import REPO, wait_until


def _worker(make_bus, name: str, hold: threading.Event | None, started: list[str]) -> FleetBus:
    """An in-process grasp worker ``name``: its first request waits for ``hold`` (so it stays busy)."""
    fleet = FleetBus(make_bus(f"grasp-{name}", identity="grasp"), worker=name)

    def handle(_req: StatusRequest) -> Reply:
        started.append(name)
        if hold is not None and len(started) == 1:
            assert hold.wait(20)
        return Reply(reason=name)

    fleet.serve("grasp/probe", StatusRequest, handle)
    fleet.inner.announce(f"grasp/{name}")
    return fleet


def test_a_request_goes_to_the_idle_worker_not_the_busy_one(make_bus):
    hold, started = threading.Event(), []
    _worker(make_bus, "w0", hold, started)
    _worker(make_bus, "w1", hold, started)
    cell_a = FleetBus(make_bus("cell-a", identity="cell"), pooled=True)
    cell_b = FleetBus(make_bus("cell-b", identity="cell"), pooled=True)  # another process's view
    pool_a, pool_b = cell_a.pool("grasp"), cell_b.pool("grasp")
    assert wait_until(lambda: set(pool_a.workers()) == set(pool_b.workers()) == {"w0", "w1"}, 10)
    out: list[str] = []
    t = threading.Thread(target=lambda: out.append(cell_a.call("grasp/probe", StatusRequest(), Reply, 30).reason))
    t.start()
    try:
        assert wait_until(lambda: len(started) == 1, 10)
        busy = started[0]
        # cell B learns of the busy worker from its load signal alone
        assert wait_until(lambda: pool_b.workers()[busy] == 1, 10), pool_b.workers()
        t0 = time.monotonic()
        other = cell_b.call("grasp/probe", StatusRequest(), Reply, 30).reason
        assert other != busy and time.monotonic() - t0 < 5
    finally:
        hold.set()
        t.join(30)
    assert out == [busy]
    assert wait_until(lambda: set(pool_b.workers().values()) == {0}, 10)


def _spawn(router: str, namespace: str, security, name: str, hold_s: float) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, str(REPO / "tests" / "fleet_worker.py"), router, namespace,
                          str(security), name, str(hold_s)], cwd=REPO, stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert p.stdout.readline().strip() == "ready", p.stdout.read()
    return p


def test_a_request_whose_worker_dies_is_answered_by_another(router, namespace, security, make_bus):
    cell = FleetBus(make_bus("cell", identity="cell"), pooled=True)
    pool = cell.pool("grasp")
    slow = _spawn(router, namespace, security, "w0", 60.0)  # would answer after a minute
    procs = [slow]
    try:
        assert wait_until(lambda: set(pool.workers()) == {"w0"}, 20)
        out: list[object] = []

        def call() -> None:
            t0 = time.monotonic()
            out.append(cell.call("grasp/probe", StatusRequest(), Reply, 60).reason)
            out.append(time.monotonic() - t0)

        t = threading.Thread(target=call)
        t.start()
        assert wait_until(lambda: pool.workers().get("w0") == 1, 20)  # w0 has it in hand
        procs.append(_spawn(router, namespace, security, "w1", 0.0))
        assert wait_until(lambda: "w1" in pool.workers(), 20)
        os.kill(slow.pid, signal.SIGKILL)  # mid-request
        t.join(30)
        assert out and out[0] == "w1", out
        assert out[1] < 30, f"the caller waited {out[1]:.1f} s"  # not the worker's minute, nor the timeout
        assert pool.resent == 1 and pool.sent == {"w0": 1, "w1": 1}
        assert wait_until(lambda: set(pool.workers()) == {"w1"}, 20)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(10)
