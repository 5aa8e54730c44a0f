"""Mappings of the infrastructure's messages: logs, liveliness, error replies."""

from __future__ import annotations

import rerun as rr

from common.messages.infra import ErrorReply, LivelinessChange, LogRecord
from common.view.convert import ViewContext, mapper

_LEVELS = {"DEBUG": rr.TextLogLevel.DEBUG, "INFO": rr.TextLogLevel.INFO, "WARNING": rr.TextLogLevel.WARN,
           "ERROR": rr.TextLogLevel.ERROR, "CRITICAL": rr.TextLogLevel.CRITICAL}


@mapper("binpick.LogRecord")
def log_record(rec: rr.RecordingStream, m: LogRecord, ctx: ViewContext) -> None:
    rec.log(f"logs/{m.service}", rr.TextLog(f"{m.logger}: {m.message}", level=_LEVELS.get(m.level, m.level)))


@mapper("binpick.LivelinessChange")
def liveliness(rec: rr.RecordingStream, m: LivelinessChange, ctx: ViewContext) -> None:
    rec.log("logs/liveliness", rr.TextLog(f"{m.service} {'appeared' if m.alive else 'VANISHED'}",
                                          level=rr.TextLogLevel.INFO if m.alive else rr.TextLogLevel.WARN))
    rec.log(f"status/alive/{m.service}", rr.Scalars(1.0 if m.alive else 0.0))


@mapper("binpick.ErrorReply")
def error_reply(rec: rr.RecordingStream, m: ErrorReply, ctx: ViewContext) -> None:
    rec.log("logs/errors", rr.TextLog(f"{m.key} ({m.kind}): {m.error}", level=rr.TextLogLevel.ERROR))
