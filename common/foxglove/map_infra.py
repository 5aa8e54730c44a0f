"""Mappings of the infrastructure's messages to foxglove.Log on /log: service logs, liveliness, error replies."""

from __future__ import annotations

from foxglove.messages import Log, LogLevel

from common.foxglove.build import stamp
from common.foxglove.mapping import FoxContext, fox_mapper
from common.messages.infra import ErrorReply, LivelinessChange, LogRecord

__all__ = ["LOG_TOPIC", "log"]

LOG_TOPIC = "/log"
_LEVELS = {"DEBUG": LogLevel.Debug, "INFO": LogLevel.Info, "WARNING": LogLevel.Warning, "ERROR": LogLevel.Error,
           "CRITICAL": LogLevel.Fatal}


def log(ctx: FoxContext, name: str, message: str, level: LogLevel = LogLevel.Info, file: str = ""):
    """One /log entry at the message's stamp: ``name`` the service it is about."""
    return LOG_TOPIC, Log(timestamp=stamp(ctx.stamp_ns), level=level, message=message, name=name, file=file)


@fox_mapper("binpick.LogRecord")
def log_record(m: LogRecord, ctx: FoxContext):
    return [log(ctx, m.service, m.message, _LEVELS.get(m.level, LogLevel.Unknown), m.logger)]


@fox_mapper("binpick.LivelinessChange")
def liveliness(m: LivelinessChange, ctx: FoxContext):
    return [log(ctx, m.service, f"{m.service} {'appeared' if m.alive else 'VANISHED'}",
                LogLevel.Info if m.alive else LogLevel.Warning, "liveliness")]


@fox_mapper("binpick.ErrorReply")
def error_reply(m: ErrorReply, ctx: FoxContext):
    return [log(ctx, m.key.split("/")[1] if m.key.count("/") >= 2 else m.key, f"{m.key} ({m.kind}): {m.error}",
                LogLevel.Error, "error reply")]
