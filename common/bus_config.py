"""Bus configuration: a JSON5 file from the repo, then environment, then CLI flags. Loopback only by default.

Resolution order (later wins): the mode's JSON5 file in ``common/zenoh/`` (or ``--zenoh-config FILE``),
``BINPICK_ROUTER`` / ``BINPICK_NAMESPACE`` / ``BINPICK_MAX_PAYLOAD_BYTES`` from the environment, then flags.
Endpoints other than ``tcp/127.0.0.1:<port>`` are refused unless ``allow_remote`` is set (multi-host
deployments in ``docker/`` set ``BINPICK_ALLOW_REMOTE=1``); multicast scouting is always forced off.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from common.errors import ConfigError

__all__ = ["DEFAULT_ROUTER", "ZENOH_CONFIG_DIR", "BusConfig", "add_bus_arguments", "check_endpoint"]

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
ZENOH_CONFIG_DIR = Path(__file__).parent / "zenoh"
_LOOPBACK = re.compile(r"^tcp/(127\.\d{1,3}\.\d{1,3}\.\d{1,3}|localhost):\d{1,5}$")


def check_endpoint(endpoint: str, allow_remote: bool = False) -> str:
    """Return ``endpoint`` if it is allowed, else raise ``ConfigError`` saying what is allowed."""
    if _LOOPBACK.match(endpoint):
        return endpoint
    if allow_remote and re.match(r"^(tcp|tls|quic)/[^/]+:\d{1,5}$", endpoint) and not re.search(
            r"0\.0\.0\.0|\[::\]", endpoint):
        return endpoint
    raise ConfigError(f"endpoint '{endpoint}' is not allowed: use tcp/127.0.0.1:<port> "
                      "(set BINPICK_ALLOW_REMOTE=1 for named hosts in a multi-host deployment)")


class BusConfig(BaseModel):
    """How a process joins the bus."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: Literal["client", "peer", "router"] = "client"
    connect: tuple[str, ...] = (DEFAULT_ROUTER,)
    listen: tuple[str, ...] = ()
    namespace: str = Field(default="", description="prefix for every key; isolates parallel cells or tests")
    max_payload_bytes: int = Field(default=64 * 2**20, gt=0, description="largest request accepted [bytes]")
    zenoh_config: Path | None = Field(default=None, description="a JSON5 file to start from")
    allow_remote: bool = False
    keep_file_endpoints: bool = Field(default=False, description="use the endpoints of ``zenoh_config`` as "
                                      "written (multi-host router files) instead of connect/listen")

    @field_validator("namespace")
    @classmethod
    def _namespace(cls, v: str) -> str:
        if v and not re.fullmatch(r"[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*", v):
            raise ValueError(f"namespace must be key chunks of letters, digits, '_' or '-', got '{v}'")
        return v

    def model_post_init(self, _ctx: object) -> None:
        for ep in (*self.connect, *self.listen):
            check_endpoint(ep, self.allow_remote)
        if self.mode == "router" and not self.listen:
            raise ConfigError("a router needs a listen endpoint, e.g. tcp/127.0.0.1:7447")

    def base_file(self) -> Path:
        return self.zenoh_config or ZENOH_CONFIG_DIR / f"{self.mode}.json5"

    @classmethod
    def router(cls, endpoint: str = DEFAULT_ROUTER, **kw: object) -> BusConfig:
        return cls(mode="router", listen=(endpoint,), connect=(), **kw)

    @classmethod
    def client(cls, router: str = DEFAULT_ROUTER, **kw: object) -> BusConfig:
        return cls(mode="client", connect=(router,), **kw)

    @classmethod
    def resolve(cls, args: argparse.Namespace | None = None, env: dict[str, str] | None = None,
                **defaults: object) -> BusConfig:
        """Defaults, then environment, then parsed flags (see ``add_bus_arguments``)."""
        env = dict(os.environ if env is None else env)
        values: dict[str, object] = dict(defaults)
        if "BINPICK_ROUTER" in env:
            values["connect"] = (env["BINPICK_ROUTER"],)
        if "BINPICK_NAMESPACE" in env:
            values["namespace"] = env["BINPICK_NAMESPACE"]
        if "BINPICK_MAX_PAYLOAD_BYTES" in env:
            values["max_payload_bytes"] = int(env["BINPICK_MAX_PAYLOAD_BYTES"])
        if env.get("BINPICK_ALLOW_REMOTE", "") in ("1", "true", "yes"):
            values["allow_remote"] = True
        if args is not None:
            if getattr(args, "router", None):
                values["connect"] = (args.router,)
            if getattr(args, "namespace", None) is not None:
                values["namespace"] = args.namespace
            if getattr(args, "zenoh_config", None):
                values["zenoh_config"] = Path(args.zenoh_config)
        mode = values.get("mode", "client")
        if mode == "router":
            values["listen"] = tuple(values.pop("connect", ()) or values.get("listen", (DEFAULT_ROUTER,)))
            values["connect"] = ()
        try:
            return cls(**values)
        except ConfigError:
            raise
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags every process shares (STYLE 9: shared flags live in one helper)."""
    g = parser.add_argument_group("bus")
    g.add_argument("--router", help=f"router endpoint (default {DEFAULT_ROUTER}, env BINPICK_ROUTER)")
    g.add_argument("--namespace", help="key namespace (env BINPICK_NAMESPACE)")
    g.add_argument("--zenoh-config", help="JSON5 Zenoh config to start from (default common/zenoh/<mode>.json5)")
