"""Docker cannot run here: parse the compose file and check every command it names is a real entry point
(tests/test_deployment.py runs its configuration on loopback)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import yaml

from common.supervisor import SERVICES

DOCKER = Path(__file__).resolve().parents[1] / "docker"


def _compose() -> dict:
    return yaml.safe_load((DOCKER / "compose.yaml").read_text())


def test_every_compose_command_is_a_real_entry_point():
    services = _compose()["services"]
    assert "router" in services
    for name, svc in services.items():
        cmd = svc["command"]
        assert cmd[:2] == ["python", "-m"], f"{name}: {cmd}"
        module = cmd[2]
        spec = importlib.util.find_spec(module)
        assert spec is not None and spec.submodule_search_locations, f"{name}: no package {module}"
        assert importlib.util.find_spec(f"{module}.__main__") is not None, f"{name}: {module} has no __main__"


def test_compose_runs_every_supervised_service_and_routes_to_the_router():
    services = _compose()["services"]
    assert set(SERVICES) <= set(services), f"compose lacks {set(SERVICES) - set(services)}"
    for name, svc in services.items():
        if name != "router":
            assert svc["environment"]["BINPICK_ROUTER"] == "tls/router:7447"
            assert "router" in svc["depends_on"]


def test_dockerfile_copies_what_exists_and_uses_the_shared_setup():
    text = (DOCKER / "Dockerfile").read_text()
    root = DOCKER.parent
    for src in re.findall(r"^COPY (\S+)", text, flags=re.M):
        assert (root / src).exists(), src
    assert "docker/setup.sh" in text
