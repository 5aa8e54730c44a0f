"""Bus configuration: a JSON5 file from the repo, then environment, then CLI flags. Loopback only by default.

Resolution order (later wins): the mode's JSON5 file in ``common/zenoh/`` (or ``--zenoh-config FILE``),
``BINPICK_ROUTER`` / ``BINPICK_NAMESPACE`` / ``BINPICK_MAX_PAYLOAD_BYTES`` from the environment, then flags.
Endpoints other than loopback ones (``tcp/`` or ``tls/`` on 127.0.0.0/8, ::1, localhost) are refused unless
``allow_remote`` is set (multi-host deployments in ``docker/`` set ``BINPICK_ALLOW_REMOTE=1``); multicast
scouting is always forced off. Every session authenticates: ``BINPICK_SECURITY_DIR`` (the stack's credentials)
and ``BINPICK_IDENTITY`` (who it is) come from the environment, never from the command line.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import re
import socket
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from common.errors import ConfigError

__all__ = ["DEFAULT_ROUTER", "ZENOH_CONFIG_DIR", "BusConfig", "add_bus_arguments", "check_endpoint",
           "free_loopback_port"]

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
ZENOH_CONFIG_DIR = Path(__file__).parent / "zenoh"
_PROTOCOLS = ("tcp", "tls")
_HOST_LABEL = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?$")
_NUMERIC_LABEL = re.compile(r"^(0[xX][0-9A-Fa-f]*|[0-9]+)$")
_ENDPOINT = re.compile(r"^(?P<proto>[a-z]+)/(?:\[(?P<v6>[^\]]+)\]|(?P<host>[^:/\[\]#?]+)):(?P<port>[0-9]{1,5})$")


def _host_kind(host: str) -> str:
    """``"loopback"``, ``"wildcard"`` (unspecified or multicast: every interface, or not one host), ``"address"``
    (a specific non-loopback IP), ``"name"`` (a DNS name) or ``"bad"`` (numeric forms that ``inet_aton`` would
    read as an address: ``0``, ``127.1``, ``0x7f.0.0.1``, ``0177.0.0.1``, ``2130706433``)."""
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        labels = host.rstrip(".").split(".")
        if host.lower() == "localhost":
            return "loopback"
        if any(_NUMERIC_LABEL.match(lb) for lb in labels) and all(
                _NUMERIC_LABEL.match(lb) for lb in labels):
            return "bad"
        if not all(_HOST_LABEL.match(lb) for lb in labels) or len(host) > 253:
            return "bad"
        return "name"
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    if ip.is_unspecified or ip.is_multicast:
        return "wildcard"
    return "loopback" if ip.is_loopback else "address"


def check_endpoint(endpoint: str, allow_remote: bool = False) -> str:
    """Return ``endpoint`` if it is allowed, else raise ``ConfigError`` saying what is allowed.

    Parsed, not pattern-matched: ``<tcp|tls>/<host>:<port>`` where host is an IP address (IPv6 in brackets)
    or a DNS name. Loopback addresses (127.0.0.0/8, ::1, localhost) always; a specific address or a host
    name only with ``allow_remote`` (a deployment that names its interfaces); the unspecified address
    (every interface: ``0.0.0.0``, ``::``, ``::0``), multicast, and numeric spellings that are not plain
    dotted quads (``0``, ``127.1``, hex, octal) never.
    """
    m = _ENDPOINT.match(endpoint)
    allowed = ("use tcp/127.0.0.1:<port> or tls/127.0.0.1:<port> (set BINPICK_ALLOW_REMOTE=1 for a deployment "
               "that names its hosts or interfaces)")
    if m is None or m["proto"] not in _PROTOCOLS or int(m["port"]) > 65535:
        raise ConfigError(f"endpoint '{endpoint}' is not allowed: not <{'|'.join(_PROTOCOLS)}>/<host>:<port>; "
                          + allowed)
    host = m["v6"] if m["v6"] is not None else m["host"]
    if m["v6"] is not None:
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise ConfigError(f"endpoint '{endpoint}' is not allowed: '[{host}]' is not an IPv6 address; "
                              + allowed) from None
    kind = _host_kind(host)
    if kind == "loopback" or (allow_remote and kind in ("address", "name")):
        return endpoint
    why = {"wildcard": "it names every interface (or a multicast group), not one host",
           "bad": f"'{host}' is neither a dotted-quad address nor a host name",
           "address": f"{host} is not a loopback address", "name": f"'{host}' is not a loopback name"}[kind]
    raise ConfigError(f"endpoint '{endpoint}' is not allowed: {why}; " + allowed)


class BusConfig(BaseModel):
    """How a process joins the bus."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: Literal["client", "router"] = "client"
    connect: tuple[str, ...] = (DEFAULT_ROUTER,)
    listen: tuple[str, ...] = ()
    namespace: str = Field(default="", description="prefix for every key; isolates parallel cells or tests")
    max_payload_bytes: int = Field(default=64 * 2**20, gt=0, description="largest request accepted [bytes]")
    zenoh_config: Path | None = Field(default=None, description="a JSON5 file to start from")
    allow_remote: bool = False
    keep_file_endpoints: bool = Field(default=False, description="use the endpoints of ``zenoh_config`` as "
                                      "written (multi-host router files) instead of connect/listen")
    security_dir: Path | None = Field(default=None, description="the stack's credentials "
                                      "(``common.security.credentials``): required, there is no open bus")
    identity: str = Field(default="", description="who this session is (a name in the security dir's "
                          "policy); a router uses its users file and policy and, to join other routers, 'router'")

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
        if self.security_dir is None:
            raise ConfigError("no credentials: every session authenticates to the router. `binpick up` generates "
                              "them into <run dir>/security; processes find them through BINPICK_SECURITY_DIR "
                              "and BINPICK_IDENTITY")
        if self.mode == "client" and not self.identity:
            raise ConfigError(f"no identity for this session (credentials in {self.security_dir}): set "
                              "BINPICK_IDENTITY or pass identity=")

    @property
    def tls(self) -> bool:
        """Whether any endpoint is a TLS one (then the security dir's ``tls/`` certificates are used)."""
        return any(ep.startswith("tls/") for ep in (*self.connect, *self.listen))

    def base_file(self) -> Path:
        return self.zenoh_config or ZENOH_CONFIG_DIR / f"{self.mode}.json5"

    @classmethod
    def router(cls, endpoint: str = DEFAULT_ROUTER, **kw: object) -> BusConfig:  # security_dir= required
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
        if env.get("BINPICK_SECURITY_DIR"):
            values["security_dir"] = Path(env["BINPICK_SECURITY_DIR"])
        if env.get("BINPICK_IDENTITY"):
            values["identity"] = env["BINPICK_IDENTITY"]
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


def free_loopback_port() -> int:
    """A TCP port free on 127.0.0.1 now (the OS's pick), for a stack, a bench or a viewer started next."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]
