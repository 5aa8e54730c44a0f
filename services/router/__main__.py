"""``python -m services.router [--listen tcp/127.0.0.1:7447]``: the Zenoh router every service connects to.

There is no zenohd on PyPI; a Python session in router mode routes pub/sub, queries and liveliness.
"""

from __future__ import annotations

import argparse
import logging
import sys

from common.bus_config import DEFAULT_ROUTER, BusConfig
from common.errors import ConfigError
from common.messages.base import Reply
from common.messages.infra import StatusRequest
from common.service_main import stop_event

log = logging.getLogger("services.router")


def main(argv: list[str] | None = None) -> int:
    from common.bus import Bus

    p = argparse.ArgumentParser(prog="python -m services.router", description=__doc__)
    p.add_argument("--listen", default=None, help=f"endpoint to listen on (default {DEFAULT_ROUTER}, "
                                                  "env BINPICK_ROUTER)")
    p.add_argument("--connect", action="append", default=[],
                   help="another host's router to join (multi-host deployments)")
    p.add_argument("--zenoh-config", help="JSON5 Zenoh config to start from")
    p.add_argument("--log-level", default="INFO")
    args = p.parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(asctime)s router %(levelname)s: %(message)s")
    try:
        cfg = BusConfig.resolve(None, mode="router")
        listen = (args.listen,) if args.listen else cfg.listen
        from_file = bool(args.zenoh_config) and not args.listen and not args.connect
        cfg = cfg.model_copy(update={"listen": listen, "connect": tuple(args.connect),
                                     "zenoh_config": args.zenoh_config, "keep_file_endpoints": from_file})
        BusConfig(**cfg.model_dump())  # re-validate the endpoints
    except ConfigError as exc:
        log.error("%s", exc)
        return 2
    stop = stop_event()
    with Bus(cfg, "router") as bus:
        # the recorder's barrier at shutdown: a reply from here follows what the router already forwarded
        bus.serve("router/drain", StatusRequest, lambda _r: Reply())
        bus.announce("router")
        if cfg.keep_file_endpoints:
            from common.bus import inspect_zenoh_config

            eps = inspect_zenoh_config(str(cfg.base_file()))
            log.info("router listening on %s, joining %s (from %s)", ", ".join(eps["listen"]),
                     ", ".join(eps["connect"]) or "none", cfg.base_file())
        else:
            log.info("router listening on %s", ", ".join(cfg.listen))
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
