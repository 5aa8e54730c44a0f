"""Messages of the infrastructure itself: error replies, liveliness changes, logs."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Message, Reply, Request

__all__ = ["ErrorReply", "LivelinessChange", "LogRecord", "RecorderStatus", "ServiceConfig", "ServiceStarted",
           "ServiceStopped", "StatusRequest", "WorkerLoad"]


class ErrorReply(Message):
    """What a service answers to a contract violation (bad payload) or a handler crash.

    Published on ``binpick/tap/<service>/<verb>/error`` so the recording shows it.
    """

    request_id: str = ""
    key: str
    kind: Literal["malformed", "invalid", "oversized", "handler", "busy", "unknown"] = Field(
        description="malformed: not JSON; invalid: not the request's schema; oversized: over the size limit; "
        "handler: the handler crashed; busy: the key's work queue was full (try again later)")
    error: str


class LivelinessChange(Message):
    """A service's liveliness token appeared or vanished (written by the recorder)."""

    service: str
    alive: bool


class LogRecord(Message):
    """A Python log record published on ``binpick/log/<service>``."""

    service: str
    level: str
    logger: str
    message: str
    pid: int = Field(ge=0)


class ServiceStarted(Message):
    """Published once by every service at start-up on ``binpick/config/<service>``: its resolved config."""

    service: str
    pid: int = Field(ge=0)
    config_json: str = Field(description="the service's resolved config as JSON")
    argv: list[str] = Field(default_factory=list)


class ServiceStopped(Message):
    """Published last by every service on ``binpick/config/<service>`` as it stops: how many samples it put on
    each key before this one, so a recording can be checked for losses (``binpick down`` drains: none)."""

    service: str
    pid: int = Field(ge=0)
    published: dict[str, int] = Field(default_factory=dict, description="key -> samples put before this one")


class StatusRequest(Request):
    """Ask a service how it is doing."""


class RecorderStatus(Reply):
    """The recorder's file and counters."""

    path: str
    written: int = Field(ge=0)
    dropped: int = Field(ge=0, description="samples lost because the writer queue was full")
    channels: int = Field(ge=0)
    queued: int = Field(ge=0)


class ServiceConfig(Reply):
    """A service's answer on ``binpick/<service>/config``: its resolved config (the recorder asks every service
    whose liveliness token appears, so the recording's metadata holds them all, whatever the start order)."""

    service: str
    pid: int = Field(ge=0)
    config_json: str
    argv: list[str] = Field(default_factory=list)


class WorkerLoad(Message):
    """One pooled worker's load, published on ``binpick/<service>/<worker>/load`` whenever it changes (a request
    taken up or answered); callers send the next request to the least loaded live worker (``common.pool``)."""

    service: str = Field(description="the worker's kind: recognition, grasp or path")
    worker: str = Field(description="its name within the pool, e.g. w0")
    depth: int = Field(ge=0, description="requests waiting or being handled")
    served: int = Field(ge=0, description="requests answered so far")
    busy_s: float = Field(ge=0, description="time spent in the handler so far [s]")
