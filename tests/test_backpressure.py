"""Back-pressure: a flood on one key gets immediate "busy" replies once its queue is full, and the same
service's other keys keep answering (the issue measured 10 s of delay on the sim's other keys under a
``sim/reset`` flood). The sim runs as its own process, as in a stack; the flood comes from another process,
as the only identity allowed to reset the sim (the cell's)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from common.messages.infra import ServiceConfig, StatusRequest
from conftest import REPO, run_module

FLOOD = 2000


@pytest.mark.slow
def test_a_reset_flood_gets_busy_replies_and_the_sims_config_key_answers_fast(router, namespace, security,
                                                                             make_bus, service_env):
    proc = run_module("sim", env=service_env)
    try:
        probe = make_bus("cell")
        probe.wait_alive(["sim"], timeout_s=60)
        for _ in range(20):  # warm
            probe.call("sim/config", StatusRequest(), ServiceConfig, 10)
        flood = subprocess.Popen([sys.executable, str(REPO / "tests" / "flood.py"), router, namespace,
                                  str(security), "cell", "sim/reset", str(FLOOD)],
                                 stdout=subprocess.PIPE, text=True)
        lat: list[float] = []
        deadline = time.monotonic() + 120
        while flood.poll() is None and time.monotonic() < deadline:
            t0 = time.perf_counter()
            probe.call("sim/config", StatusRequest(), ServiceConfig, 10)
            lat.append(time.perf_counter() - t0)
        out = json.loads(flood.communicate(timeout=60)[0].strip().splitlines()[-1])
        kinds = out["kinds"]
        p99_ms = float(np.percentile(np.asarray(lat) * 1e3, 99))
        print(f"flood of {FLOOD} sim/reset: {kinds} in {out['seconds']:.1f} s; sim/config meanwhile: "
              f"{len(lat)} calls, median {np.median(lat) * 1e3:.1f} ms, p99 {p99_ms:.1f} ms")
        assert sum(kinds.values()) == FLOOD and kinds.get("busy", 0) >= FLOOD // 2 and kinds.get("reply", 0) >= 1
        assert set(kinds) <= {"busy", "reply"}
        assert len(lat) >= 50 and p99_ms < 100.0
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_a_full_queue_answers_busy_at_once_and_other_keys_keep_serving(make_bus, router, namespace, security):
    import threading

    from common.bus import RawSession
    from common.messages.base import Reply, Request
    from common.security import Credentials

    class Slow(Request):
        pass

    release = threading.Event()
    srv, cli = make_bus("srv"), make_bus("cli")
    srv.serve("echo/slow", Slow, lambda _r: (release.wait(10), Reply())[1], capacity=2)
    srv.serve("echo/fast", Slow, lambda _r: Reply())
    srv.announce("echo")
    cli.wait_alive(["echo"], 10)
    cli.call("echo/fast", Slow(), Reply, 5)
    cred = Credentials(security).identity("cli")
    out: list = []
    with RawSession(router, namespace, cred.user, cred.password) as raw:
        flood = threading.Thread(target=lambda: out.extend(raw.flood("echo/slow", b"{}", 50, timeout_s=20)))
        flood.start()
        t0 = time.perf_counter()
        fast = [cli.call("echo/fast", Slow(), Reply, 5) for _ in range(20)]
        fast_s = time.perf_counter() - t0
        release.set()
        flood.join(timeout=30)
    kinds = [json.loads(r[0][1])["kind"] if not r[0][0] else "reply" for r in out if r]
    assert len(kinds) == 50 and kinds.count("busy") >= 45 and kinds.count("reply") >= 1, kinds
    assert len(fast) == 20 and fast_s < 5
