"""Rules a reviewer checks first: zenoh only in common/bus.py; every Zenoh config loopback-only, no
multicast."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from common.bus_config import BusConfig, check_endpoint
from common.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
CODE_DIRS = ("cli", "common", "services", "sim", "tests", "docker")


def _python_files():
    for d in CODE_DIRS:
        yield from (REPO / d).rglob("*.py")


def test_only_the_bus_module_imports_zenoh():
    offenders = []
    for path in _python_files():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(n == "zenoh" or n.startswith("zenoh.") for n in names):
                offenders.append(str(path.relative_to(REPO)))
    assert offenders == ["common/bus.py"], offenders


def _zenoh_configs():
    return sorted(p for p in REPO.rglob("*.json5") if ".venv" not in p.parts)


def test_there_are_zenoh_configs():
    assert {p.name for p in _zenoh_configs()} >= {"client.json5", "router.json5"}


@pytest.mark.parametrize("path", _zenoh_configs(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_zenoh_config_is_loopback_without_multicast(path):
    from common.bus import inspect_zenoh_config

    info = inspect_zenoh_config(str(path))
    assert info["multicast"] is False, f"{path} enables multicast scouting"
    remote_ok = "docker" in path.parts  # a multi-host deployment names its hosts
    for ep in info["listen"] + info["connect"]:
        check_endpoint(ep, allow_remote=remote_ok)
        assert not re.search(r"0\.0\.0\.0|\[::\]", ep), f"{path} listens on all interfaces: {ep}"


def test_no_config_text_enables_multicast_or_wildcard_listen():
    bad = []
    for p in [*_zenoh_configs(), *_python_files(), *(REPO / "docker").rglob("*.yaml")]:
        text = p.read_text()
        if re.search(r"multicast[^,}\n]*enabled[^,}\n]*true|tcp/0\.0\.0\.0|tcp/\[::\]", text):
            if p.name != "test_house_rules.py":
                bad.append(str(p.relative_to(REPO)))
    assert not bad


# spelled in pieces so that a text search for wildcard endpoints finds configs, not this test
_ANY_V4, _ANY_V6 = "tcp/" + ".".join("0" * 4) + ":7447", "tcp/" + "[::]" + ":7447"


@pytest.mark.parametrize("ep", [_ANY_V4, _ANY_V6, "tcp/192.168.1.4:7447", "udp/127.0.0.1:1", "tcp/0:7447",
                                "tcp/[::0]:7447", "tcp/[0:0::0]:7447", "tcp/[::ffff:0.0.0.0]:7447",
                                "tcp/0x7f.0.0.1:7447", "tcp/0177.0.0.1:7447", "tcp/127.1:7447",
                                "tcp/2130706433:7447", "tcp/224.0.0.1:7447", "tcp/127.0.0.1:99999",
                                "tcp/127.0.0.1:7447#iface=eth0", "tcp/router:7447", "tcp/[::2]:7447"])
def test_non_loopback_endpoints_are_refused(ep):
    with pytest.raises(ConfigError, match="not allowed"):
        check_endpoint(ep)


@pytest.mark.parametrize("ep", ["tcp/127.0.0.1:7447", "tls/127.0.0.1:7447", "tcp/127.3.2.1:1", "tcp/[::1]:7447",
                                "tcp/localhost:7447", "tcp/[::ffff:127.0.0.1]:7447"])
def test_loopback_endpoints_are_allowed(ep):
    assert check_endpoint(ep) == ep


@pytest.mark.parametrize("ep, ok", [("tcp/router:7447", True), ("tls/cell-host-a:7447", True),
                                    ("tcp/10.1.2.3:7447", True), (_ANY_V4, False), ("tcp/[::0]:7447", False),
                                    ("tcp/0:7447", False), ("tcp/0x0a.0.0.1:7447", False),
                                    ("tcp/224.0.0.1:7447", False)])
def test_a_deployment_names_its_hosts_but_never_every_interface(ep, ok):
    if ok:
        assert check_endpoint(ep, allow_remote=True) == ep
    else:
        with pytest.raises(ConfigError, match="not allowed"):
            check_endpoint(ep, allow_remote=True)


def test_a_session_without_credentials_is_refused_before_it_opens():
    with pytest.raises(ConfigError, match="no credentials"):
        BusConfig.client("tcp/127.0.0.1:7447")


def test_env_and_flags_override_in_order():
    import argparse

    cfg = BusConfig.resolve(argparse.Namespace(router="tcp/127.0.0.1:9000", namespace=None, zenoh_config=None),
                            env={"BINPICK_ROUTER": "tcp/127.0.0.1:8000", "BINPICK_NAMESPACE": "cellA",
                                 "BINPICK_SECURITY_DIR": "/run/x", "BINPICK_IDENTITY": "sim"}, identity="cell")
    assert cfg.connect == ("tcp/127.0.0.1:9000",) and cfg.namespace == "cellA"
    assert cfg.security_dir == Path("/run/x") and cfg.identity == "sim"
