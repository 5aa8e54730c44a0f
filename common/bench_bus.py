"""``binpick bench bus``: RPC round trips through the router (small message, 9,000-point cloud) and the
recorder's sustained throughput. Every process is a real one: router, echo server, recorder, and this client.

``python -m common.bench_bus --serve`` is the echo server it starts.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from common.bus_config import BusConfig, free_loopback_port
from common.messages import register_message
from common.messages.base import Float32Array, Reply, Request
from common.messages.infra import LogRecord, RecorderStatus, StatusRequest

__all__ = ["add_arguments", "render", "run"]


@register_message
class BenchPing(Request):
    """A small request (or a cloud) for the bus benchmark."""

    text: str = "ping"
    points: Float32Array(3) | None = None


@register_message
class BenchPong(Reply):
    text: str = "pong"
    points: Float32Array(3) | None = None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calls", type=int, default=2000, help="small-message round trips")
    p.add_argument("--cloud-calls", type=int, default=300, help="9,000-point cloud round trips")
    p.add_argument("--duration", type=float, default=60.0, help="recorder throughput run [s]")
    p.add_argument("--rate", type=float, default=12000.0, help="offered publish rate [msg/s]")



def _credentials(root: Path) -> Path:
    """The stack's identities plus the echo server and this client, generated as ``binpick up`` does: the
    benchmark measures the bus as it runs, authenticated and under the router's access control."""
    from common.security import Grant, ensure_credentials, service_grant, stack_policy

    policy = stack_policy().with_grants(
        service_grant("benchecho"),
        Grant(identity="bench", serves=("bench",), queries=("benchecho/*", "recorder/status")))
    return ensure_credentials(root, policy).root


def _stats_ms(samples: list[float]) -> dict:
    a = np.asarray(samples) * 1e3
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)), "n": len(a)}


def _start(module: str, *args: str, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, *args], env={**os.environ, **env},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def run(args: argparse.Namespace) -> dict:
    from common.bus import Bus

    port = free_loopback_port()
    router = f"tcp/127.0.0.1:{port}"
    ns = "bench" + uuid.uuid4().hex[:8]
    out_dir = Path(tempfile.mkdtemp(prefix="binpick-bench-bus-"))
    security = _credentials(out_dir / "security")
    env = {"BINPICK_ROUTER": router, "BINPICK_NAMESPACE": ns, "BINPICK_SECURITY_DIR": str(security)}
    (out_dir / "rec.json").write_text(json.dumps({"output_dir": str(out_dir), "session": "benchbus"}))
    procs = [_start("services.router", "--listen", router, env=env)]
    try:
        procs.append(_start("common.bench_bus", "--serve", env=env))
        procs.append(_start("services.recorder", "--config", str(out_dir / "rec.json"), env=env))
        with Bus(BusConfig.client(router, namespace=ns, security_dir=security, identity="bench"), "bench") as bus:
            bus.wait_alive(["benchecho", "recorder"], 60)
            figures = {"transport": "client -> router -> client, loopback, separate processes, "
                                    "authenticated, router access control on"}
            small = BenchPing()
            for _ in range(50):
                bus.call("benchecho/echo", small, BenchPong, 5)
            t = []
            for _ in range(args.calls):
                t0 = time.perf_counter()
                bus.call("benchecho/echo", BenchPing(), BenchPong, 5)
                t.append(time.perf_counter() - t0)
            figures["rpc_small"] = _stats_ms(t)
            pts = np.random.default_rng(0).uniform(-1, 1, (9000, 3)).astype(np.float32)
            t = []
            for _ in range(args.cloud_calls):
                t0 = time.perf_counter()
                rep = bus.call("benchecho/echo", BenchPing(points=pts), BenchPong, 10)
                t.append(time.perf_counter() - t0)
            assert rep.points is not None and rep.points.shape == (9000, 3)
            figures["rpc_cloud_9000"] = {**_stats_ms(t), "direction": "cloud both ways"}
            figures["recorder"] = _throughput(bus, args.duration, args.rate)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    return figures


def _throughput(bus, duration_s: float, rate: float) -> dict:
    status = lambda: bus.call("recorder/status", StatusRequest(), RecorderStatus, 10)  # noqa: E731
    deadline = time.monotonic() + 10
    while status().written == 0 and time.monotonic() < deadline:  # barrier: the recorder's subscription is up
        bus.publish("bench/probe", LogRecord(service="bench", level="INFO", logger="b", message="probe", pid=0))
        time.sleep(0.05)
    before = status()
    sent, t0 = 0, time.monotonic()
    period = 1.0 / rate
    while True:
        now = time.monotonic()
        if now - t0 >= duration_s:
            break
        due = int((now - t0) / period) + 1
        while sent < due:
            bus.publish("bench/log", LogRecord(service="bench", level="INFO", logger="b",
                                               message=f"m{sent}", pid=0))
            sent += 1
    elapsed = time.monotonic() - t0
    deadline = time.monotonic() + 30
    while (st := status()).written - before.written < sent and time.monotonic() < deadline:
        time.sleep(0.1)
    drained = time.monotonic() - t0
    # each status call adds a request and a reply tap: count only the published samples
    recorded = min(st.written - before.written, sent)
    return {"duration_s": round(elapsed, 2), "offered_msg_per_s": round(sent / elapsed, 1),
            "recorded_msg_per_s": round(recorded / drained, 1), "sent": sent, "recorded": recorded,
            "dropped": st.dropped - before.dropped, "lost": sent - recorded}


def render(f: dict) -> str:
    r = f["recorder"]
    return "\n".join([
        f"bus benchmark ({f['transport']})",
        f"  RPC small message   median {f['rpc_small']['median_ms']:.3f} ms   p99 {f['rpc_small']['p99_ms']:.3f} ms"
        f"   (goal median <= 1 ms)",
        f"  RPC 9,000-pt cloud  median {f['rpc_cloud_9000']['median_ms']:.3f} ms   "
        f"p99 {f['rpc_cloud_9000']['p99_ms']:.3f} ms   (goal median <= 5 ms)",
        f"  recorder            {r['recorded_msg_per_s']:.0f} msg/s sustained over {r['duration_s']:.0f} s, "
        f"offered {r['offered_msg_per_s']:.0f}, dropped {r['dropped']}, lost {r['lost']}",
        "                      (goal >= 10,000 msg/s, 0 dropped)",
    ])


def _serve(argv: list[str]) -> int:
    from common.service_main import run_service

    def register(bus, _cfg):
        bus.serve("benchecho/echo", BenchPing, lambda q: BenchPong(text=q.text, points=q.points))

    from pydantic import BaseModel

    class NoConfig(BaseModel):
        pass

    return run_service("benchecho", register, NoConfig, argv)


if __name__ == "__main__":
    if "--serve" not in sys.argv[1:]:
        sys.exit("usage: python -m common.bench_bus --serve [bus flags]  (the benchmark is `binpick bench bus`)")
    sys.exit(_serve([a for a in sys.argv[1:] if a != "--serve"]))
