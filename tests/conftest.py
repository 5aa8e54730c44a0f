"""Shared fixtures: a Zenoh router on a free loopback port, buses in a unique namespace per test."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def namespace() -> str:
    return "t" + uuid.uuid4().hex[:10]


@pytest.fixture
def router(port):
    """An in-process Zenoh router on tcp/127.0.0.1:<free port>; yields its endpoint."""
    from common.bus import Bus
    from common.bus_config import BusConfig

    ep = f"tcp/127.0.0.1:{port}"
    bus = Bus(BusConfig.router(ep), "router")
    yield ep
    bus.close()


@pytest.fixture
def make_bus(router, namespace):
    """Factory of client buses joined to the test's router and namespace; all closed at teardown."""
    from common.bus import Bus
    from common.bus_config import BusConfig

    made = []

    def make(name: str = "client", **kw):
        bus = Bus(BusConfig.client(router, namespace=namespace, **kw), name)
        made.append(bus)
        return bus

    yield make
    for b in reversed(made):
        b.close()


def run_module(module: str, *args: str, env: dict | None = None) -> subprocess.Popen:
    """Start ``python -m module`` from the repo root; the caller ends it by its PID."""
    e = {**os.environ, **(env or {})}
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=REPO, env=e,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_until(pred, timeout_s: float = 10.0, step_s: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return pred()
