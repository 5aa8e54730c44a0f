"""The Zenoh configuration of a binpick session (``common.bus``: the only package that imports zenoh): mode,
loopback endpoints, no multicast scouting, the credentials and, for the router, the access control and TLS."""

from __future__ import annotations

import json
from typing import Any

import zenoh

from common.bus_config import BusConfig, check_endpoint
from common.errors import BusError
from common.security.credentials import Credentials
from common.security.policy import render_acl
from common.security.tls import tls_files

__all__ = ["inspect_zenoh_config", "zenoh_config"]


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    """The Zenoh config for ``cfg``: its JSON5 base file, then the resolved endpoints, the credentials (and for
    a router its users file and access control, rendered for the namespace), TLS for ``tls/`` endpoints;
    multicast always off."""
    try:
        zc = zenoh.Config.from_file(str(cfg.base_file()))
    except Exception as exc:
        raise BusError(f"cannot read Zenoh config '{cfg.base_file()}': {exc}") from exc
    zc.insert_json5("mode", json.dumps(cfg.mode))
    zc.insert_json5("scouting/multicast/enabled", "false")
    tls = cfg.tls
    if cfg.keep_file_endpoints:
        info = inspect_zenoh_config(str(cfg.base_file()))
        for ep in info["listen"] + info["connect"]:
            check_endpoint(ep, cfg.allow_remote)
        tls = any(ep.startswith("tls/") for ep in info["listen"] + info["connect"])
    else:
        zc.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
        zc.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    if cfg.namespace:
        zc.insert_json5("namespace", json.dumps(cfg.namespace))
    _secure(zc, cfg, tls)
    return zc


def _secure(zc: zenoh.Config, cfg: BusConfig, tls: bool) -> None:
    """Authentication, access control (router) and TLS: always on, there is no open mode."""
    cred = Credentials(cfg.security_dir)
    usrpwd: dict[str, str] = {}
    if cfg.mode == "router":
        cred.check_private(cred.users_file)
        usrpwd["dictionary_file"] = str(cred.users_file)
        zc.insert_json5("access_control", json.dumps(render_acl(cred.policy(), cfg.namespace)))
        if cred.identity_file("router").exists():  # to join other routers (multi-host)
            usrpwd.update(cred.identity("router")._asdict())
    else:
        usrpwd.update(cred.identity(cfg.identity)._asdict())
    zc.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
    if tls:
        files = tls_files(cred.tls_dir)
        for f in (files.ca, *((files.cert, files.key) if cfg.mode == "router" else ())):
            cred.check_private(f)
        link = {"root_ca_certificate": str(files.ca), "verify_name_on_connect": True}
        if cfg.mode == "router":
            link.update(listen_certificate=str(files.cert), listen_private_key=str(files.key),
                        connect_certificate=str(files.cert), connect_private_key=str(files.key))
        zc.insert_json5("transport/link/tls", json.dumps(link))


def inspect_zenoh_config(path: str) -> dict[str, Any]:
    """Multicast flag and every endpoint of a JSON5 Zenoh config file (for the loopback-only test)."""
    zc = zenoh.Config.from_file(path)

    def endpoints(section: str) -> list[str]:
        v = json.loads(zc.get_json(f"{section}/endpoints"))
        return [e for vals in v.values() for e in vals] if isinstance(v, dict) else list(v)

    return {"multicast": json.loads(zc.get_json("scouting/multicast/enabled")),
            "mode": json.loads(zc.get_json("mode")),
            "listen": endpoints("listen") if json.loads(zc.get_json("mode")) != "client" else [],
            "connect": endpoints("connect")}
