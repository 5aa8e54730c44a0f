"""The shared ``__main__`` of every service: parse flags, open the bus, register, announce, wait for SIGTERM.

``python -m services.<name> [--router EP] [--namespace NS] [--config FILE.json]``
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel

from common.bus_config import BusConfig, add_bus_arguments
from common.errors import BinpickError, BusError, ConfigError
from common.fleet_bus import FleetRole
from common.messages.infra import LogRecord, ServiceConfig, ServiceStarted, ServiceStopped, StatusRequest

__all__ = ["BusLogHandler", "StopEvent", "load_config", "main_parser", "run_service", "stop_event"]

C = TypeVar("C", bound=BaseModel)
log = logging.getLogger(__name__)


class BusLogHandler(logging.Handler):
    """Publishes log records on ``binpick/log/<service>`` so they land in the recording."""

    def __init__(self, bus: Any, service: str, level: int = logging.INFO):
        super().__init__(level)
        self.bus, self.service = bus, service
        self._local = threading.local()

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(self._local, "busy", False):  # a log line raised while publishing one
            return
        self._local.busy = True
        try:
            self.bus.publish(f"log/{self.service}", LogRecord(
                service=self.service, level=record.levelname, logger=record.name,
                message=self.format(record), pid=os.getpid()))
        except Exception:
            pass
        finally:
            self._local.busy = False


def _await_recorder(bus: Any, name: str, timeout_s: float) -> bool:
    """Whether the recorder is alive and its subscription matches ``config/<name>`` within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    try:
        bus.wait_alive(["recorder"], timeout_s=timeout_s)
    except BusError:
        return False
    return bus.wait_subscriber(f"config/{name}", ServiceStarted, max(0.1, deadline - time.monotonic()))


def load_config(cfg_type: type[C], path: str | None) -> C:
    """The service config: defaults, or a JSON file validated against ``cfg_type``."""
    if not path:
        return cfg_type()
    try:
        return cfg_type.model_validate_json(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read config file '{path}': {exc}") from exc
    except ValueError as exc:
        raise ConfigError(f"config file '{path}' is not a valid {cfg_type.__name__}: {exc}") from exc


class StopEvent(threading.Event):
    """Set by SIGTERM (supervisord's stop) or SIGINT (Ctrl-C).

    ``wait()`` without a timeout polls: the kernel may deliver a process signal to any thread, and when it
    lands on one of zenoh's threads CPython only flags it, so a main thread blocked in a plain
    ``Event.wait()`` would never run the handler and the service would ignore its stop.
    """

    POLL_S = 0.2

    def wait(self, timeout: float | None = None) -> bool:
        if timeout is not None:
            return super().wait(timeout)
        while not super().wait(self.POLL_S):
            pass
        return True


def stop_event() -> StopEvent:
    """A :class:`StopEvent` wired to SIGTERM and SIGINT."""
    stop = StopEvent()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    return stop


def main_parser(name: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"python -m services.{name}", description=f"binpick {name} service")
    add_bus_arguments(p)
    p.add_argument("--config", help="JSON file with the service config (default: built-in defaults)")
    p.add_argument("--log-level", default=os.environ.get("BINPICK_LOG_LEVEL", "INFO"))
    return p


def run_service(name: str, register: Callable[[Any, Any], None], cfg_type: type[BaseModel],
                argv: list[str] | None = None) -> int:
    """Run service ``name`` until SIGTERM/SIGINT; returns the exit code.

    ``register(bus, cfg)`` wires the handlers; if it returns a callable, that is called on the way out.
    """
    from common.bus import Bus  # the only zenoh importer, loaded at the process boundary

    args = main_parser(name).parse_args(argv)
    logging.basicConfig(level=args.log_level, stream=sys.stderr,
                        format=f"%(asctime)s {name} %(levelname)s %(name)s: %(message)s")
    try:
        cfg = load_config(cfg_type, args.config)
        bus_cfg = BusConfig.resolve(args, identity=name)
        role = FleetRole.from_env(dict(os.environ))
    except ConfigError as exc:
        log.error("%s", exc)
        return 2
    kind, name = name, role.service_name(name)  # in a fleet: cell0/sim, recognition/w1
    stop = stop_event()
    with Bus(bus_cfg, name) as bus:
        # in a stack with a recorder, publish nothing before it listens (nothing is lost at start-up either):
        # the recorder's liveliness token comes after its subscription, and it must be the recorder's, not a
        # live viewer's (`binpick view --live` subscribes to everything too and may have been there first)
        await_s = float(os.environ.get("BINPICK_AWAIT_RECORDER_S", "0") or 0)
        if await_s > 0 and not _await_recorder(bus, name, await_s):
            log.warning("no recorder listening after %.0f s; starting anyway", await_s)
        handler = BusLogHandler(bus, name)
        logging.getLogger().addHandler(handler)
        log.info("%s config: %s", name, cfg.model_dump_json())
        bus.publish(f"config/{name}", ServiceStarted(service=name, pid=os.getpid(),
                                                     config_json=cfg.model_dump_json(),
                                                     argv=list(sys.argv)))
        try:
            on_stop = register(role.wrap(bus), cfg)
        except BinpickError as exc:  # a catalogue or scene it cannot load: say so and exit non-zero
            log.error("%s cannot start: %s", name, exc)
            return 2
        bus.serve(f"{name}/config", StatusRequest, lambda _req: ServiceConfig(
            service=name, pid=os.getpid(), config_json=cfg.model_dump_json(), argv=list(sys.argv)))
        bus.announce(name)
        log.info("%s ready (%s, pid %d, router %s, namespace '%s')", name, kind, os.getpid(),
                 ",".join(bus_cfg.connect) or "-", bus_cfg.namespace)
        stop.wait()
        log.info("%s stopping", name)
        if callable(on_stop):
            on_stop()
        logging.getLogger().removeHandler(handler)
        # last: what it published, so the recording can be checked for losses (closing the bus flushes it)
        bus.publish(f"config/{name}", ServiceStopped(service=name, pid=os.getpid(), published=bus.published()))
    return 0


def dump_json(model: BaseModel) -> str:
    return json.dumps(json.loads(model.model_dump_json()), indent=2)
