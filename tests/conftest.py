"""Shared fixtures: a Zenoh router on a free loopback port with access control (as ``binpick up`` starts it),
credentials generated per test, buses in a unique namespace per test, and simulated scan sets (the tests make
their own data, generated or carried in the repository)."""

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


def policy_for_tests():
    """The stack's grants plus the test-only identities: ``srv`` serves the contract tests' keys, ``cli``
    calls them, ``pub`` publishes bursts and asks the recorder's status."""
    from common.security import Grant, stack_policy

    return stack_policy().with_grants(
        Grant(identity="srv", serves=("srv", "echo", "thing", "stream")),
        Grant(identity="cli", queries=("echo/*", "nobody/*"), subscribes=("**",)),
        Grant(identity="pub", serves=("pub", "burst", "crash", "probe"), queries=("recorder/status",)),
    )


def make_credentials(root: Path) -> Path:
    """Credentials for every identity of ``policy_for_tests`` in ``root`` (what ``binpick up`` generates)."""
    from common.security import ensure_credentials

    return ensure_credentials(root, policy_for_tests()).root


@pytest.fixture
def security(tmp_path_factory) -> Path:
    """This test's credentials directory."""
    return make_credentials(tmp_path_factory.mktemp("cred") / "security")


@pytest.fixture
def router(port, security, namespace):
    """An in-process Zenoh router on tcp/127.0.0.1:<free port> with authentication and access control for the
    test's namespace (as a stack's router gets its namespace); yields its endpoint."""
    from common.bus import Bus
    from common.bus_config import BusConfig

    ep = f"tcp/127.0.0.1:{port}"
    bus = Bus(BusConfig.router(ep, security_dir=security, namespace=namespace), "router")
    yield ep
    bus.close()


@pytest.fixture
def service_env(router, namespace, security) -> dict:
    """The environment a service process needs to join the test's router (its identity is its name)."""
    return {"BINPICK_ROUTER": router, "BINPICK_NAMESPACE": namespace, "BINPICK_SECURITY_DIR": str(security)}


@pytest.fixture
def make_bus(router, namespace, security):
    """Factory of client buses joined to the test's router and namespace as identity ``name`` (or
    ``identity=``); all closed at teardown."""
    from common.bus import Bus
    from common.bus_config import BusConfig

    made = []

    def make(name: str, identity: str | None = None, **kw):
        bus = Bus(BusConfig.client(router, namespace=namespace, security_dir=security,
                                   identity=identity or name, **kw), name)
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


@pytest.fixture(scope="session")
def scan_set(tmp_path_factory):
    """Factory ``scan_set(kind, seed, sigma_mm, walls="keep")`` -> the path of a simulated scan set in the
    recognition-bench format (``sim.scanset``: the pile settled by the sim, its LRF cast from the bench's four
    viewpoints), generated once per session (~0.3 s each) and deterministic given the arguments."""
    root = tmp_path_factory.mktemp("scansets")
    made: dict[tuple, Path] = {}
    core = []

    def make(kind: str, seed: int, sigma_mm: float, walls: str = "keep") -> Path:
        key = (kind, seed, sigma_mm, walls)
        if key not in made:
            from sim.core import SimCore
            from sim.scanset import file_name, generate, write

            if not core:
                core.append(SimCore())
            s = generate(kind, seed, sigma_mm / 1000.0, core=core[0], walls=walls)
            made[key] = write(root / walls / file_name(kind, seed, sigma_mm / 1000.0), s)
        return made[key]

    return make
