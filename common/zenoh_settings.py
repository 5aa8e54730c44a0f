"""What a binpick Zenoh session is configured with, as JSON5 settings (pure: ``common.bus`` applies them to a
``zenoh.Config``, the only place that imports zenoh): mode, loopback endpoints, no multicast scouting, the
credentials and, for the router, the access control and TLS."""

from __future__ import annotations

import json

from common.bus_config import BusConfig, check_endpoint
from common.security.credentials import Credentials
from common.security.policy import render_acl
from common.security.tls import tls_files

__all__ = ["Settings", "raw_settings", "session_settings"]

Settings = list[tuple[str, str]]
"""(config key, its JSON5 value) in the order they are inserted."""


def session_settings(cfg: BusConfig, file_endpoints: list[str] | None = None) -> Settings:
    """The settings over ``cfg``'s base file: the resolved endpoints (or, with ``keep_file_endpoints``, the
    file's own ``file_endpoints``, checked), the credentials (and for a router its users file and access
    control, rendered for the namespace), TLS for ``tls/`` endpoints; multicast always off."""
    out: Settings = [("mode", json.dumps(cfg.mode)), ("scouting/multicast/enabled", "false")]
    tls = cfg.tls
    if cfg.keep_file_endpoints:
        for ep in file_endpoints or ():
            check_endpoint(ep, cfg.allow_remote)
        tls = any(ep.startswith("tls/") for ep in file_endpoints or ())
    else:
        out += [("listen/endpoints", json.dumps(list(cfg.listen))),
                ("connect/endpoints", json.dumps(list(cfg.connect)))]
    if cfg.namespace:
        out.append(("namespace", json.dumps(cfg.namespace)))
    return out + _secure(cfg, tls)


def _secure(cfg: BusConfig, tls: bool) -> Settings:
    """Authentication, access control (router) and TLS: always on, there is no open mode."""
    cred = Credentials(cfg.security_dir)
    out: Settings = []
    usrpwd: dict[str, str] = {}
    if cfg.mode == "router":
        cred.check_private(cred.users_file)
        usrpwd["dictionary_file"] = str(cred.users_file)
        out.append(("access_control", json.dumps(render_acl(cred.policy(), cfg.namespace))))
        if cred.identity_file("router").exists():  # to join other routers (multi-host)
            usrpwd.update(cred.identity("router")._asdict())
    else:
        usrpwd.update(cred.identity(cfg.identity)._asdict())
    out.append(("transport/auth/usrpwd", json.dumps(usrpwd)))
    if tls:
        files = tls_files(cred.tls_dir)
        for f in (files.ca, *((files.cert, files.key) if cfg.mode == "router" else ())):
            cred.check_private(f)
        link = {"root_ca_certificate": str(files.ca), "verify_name_on_connect": True}
        if cfg.mode == "router":
            link.update(listen_certificate=str(files.cert), listen_private_key=str(files.key),
                        connect_certificate=str(files.cert), connect_private_key=str(files.key))
        out.append(("transport/link/tls", json.dumps(link)))
    return out


def raw_settings(endpoint: str, namespace: str = "", user: str | None = None, password: str | None = None,
                 ca_file: str | None = None, connect_timeout_ms: int = 3000) -> Settings:
    """A bare client session as any local process could open one (``common.bus.RawSession``): the given user
    and password or none, loopback, no multicast."""
    check_endpoint(endpoint)
    out: Settings = [("mode", json.dumps("client")), ("scouting/multicast/enabled", "false"),
                     ("connect/endpoints", json.dumps([endpoint])), ("connect/timeout_ms", str(connect_timeout_ms))]
    if namespace:
        out.append(("namespace", json.dumps(namespace)))
    if user is not None:
        out.append(("transport/auth/usrpwd", json.dumps({"user": user, "password": password or ""})))
    if ca_file:
        out.append(("transport/link/tls", json.dumps({"root_ca_certificate": ca_file})))
    return out
