"""Calls that survive a service restart: on a timeout, wait for the service's liveliness token (the
supervisor restarts it) and retry, a bounded number of times."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, TypeVar

from common.errors import BusError, CallTimeout
from common.messages.base import Message, Request, new_request_id

__all__ = ["ResilientCaller", "ServiceLost"]

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)


class ServiceLost(BusError):
    """A service stayed away longer than the cell waits for it."""


class ResilientCaller:
    def __init__(self, bus: Any, retries: int, return_wait_s: float,
                 on_wait: Callable[[str, str], None] | None = None, stateful: tuple[str, ...] = ()):
        self.bus, self.retries, self.return_wait_s = bus, retries, return_wait_s
        self.stateful = stateful
        self.on_wait = on_wait or (lambda service, why: None)
        self.waits: list[str] = []

    def call(self, key: str, request: Request, reply_type: type[M], timeout_s: float) -> M:
        service = key.split("/")[0]
        for attempt in range(self.retries + 1):
            try:
                return self.bus.call(key, request, reply_type, timeout_s)
            except CallTimeout as exc:
                if service in self.stateful:
                    # a restarted hardware process has lost the scene: retrying would act on another world
                    raise ServiceLost(f"{service} did not answer ({exc}); it holds the physical state, so the "
                                      "session cannot go on: reset and run again") from exc
                if attempt == self.retries:
                    raise ServiceLost(f"{service}: {exc} (after {self.retries} retries)") from exc
                self.on_wait(service, str(exc))
                t0 = time.monotonic()
                try:
                    self.bus.wait_alive([service], timeout_s=self.return_wait_s)
                except BusError as lost:
                    raise ServiceLost(f"{service} did not come back within {self.return_wait_s:g} s: "
                                      f"{lost}") from lost
                waited = time.monotonic() - t0
                self.waits.append(f"{service}: waited {waited:.1f} s after '{exc}'")
                log.warning("%s was gone; back after %.1f s, retrying %s", service, waited, key)
                request = request.model_copy(update={"request_id": new_request_id()})
        raise AssertionError("unreachable")
