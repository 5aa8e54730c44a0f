"""Messages of the infrastructure itself: error replies, liveliness changes, logs."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Message

__all__ = ["ErrorReply", "LivelinessChange", "LogRecord"]


class ErrorReply(Message):
    """What a service answers to a contract violation (bad payload) or a handler crash.

    Published on ``binpick/tap/<service>/<verb>/error`` so the recording shows it.
    """

    request_id: str = ""
    key: str
    kind: Literal["malformed", "invalid", "oversized", "handler", "unknown"]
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
