"""Recorder wiring: ``binpick/**`` and liveliness changes -> one MCAP file per session, with Foxglove channels
beside the binpick ones (``services.recorder.foxglove``) and the robot's URDF attached."""

from __future__ import annotations

import datetime as dt
import json
import logging
import os
import queue
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from common.errors import BusError
from common.foxglove import schema_specs
from common.foxglove.robot import viewer_urdf
from common.messages import wire_name
from common.messages.base import Reply
from common.messages.infra import LivelinessChange, RecorderStatus, ServiceConfig, StatusRequest
from common.parts.lookup import PARTS_METADATA, catalogue_specs
from services.recorder.config import RecorderConfig
from services.recorder.foxglove import FoxgloveTap
from services.recorder.writer import McapSessionWriter

__all__ = ["git_revision", "register", "session_path"]

log = logging.getLogger(__name__)


def git_revision(cwd: Path | None = None) -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd or Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        rev = out.stdout.strip() or "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=cwd or Path(__file__).parent, capture_output=True, text=True, timeout=5)
        return rev + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def session_path(cfg: RecorderConfig, now: dt.datetime | None = None) -> Path:
    if cfg.path is not None:
        return Path(cfg.path)
    now = now or dt.datetime.now(dt.UTC)
    return Path(cfg.output_dir) / f"{now.strftime('%Y%m%dT%H%M%SZ')}_{cfg.session}.mcap"


def drain(bus: Any, alive_now: set[str], timeout_s: float) -> None:
    """Before the file closes: wait (bounded) until the services stopped before the recorder (``binpick
    down`` stops it after them) have left (their last samples precede their liveliness ending), then a round
    trip through the router twice: its reply comes after what it had already forwarded here."""
    deadline = time.monotonic() + timeout_s
    while alive_now - {"router", "recorder"} and time.monotonic() < deadline:
        time.sleep(0.02)
    for _ in range(2):
        try:
            bus.call("router/drain", StatusRequest(), Reply, timeout_s=2)
        except BusError:
            break
    time.sleep(0.05)


def register(bus: Any, cfg: RecorderConfig) -> Callable[[], None]:
    path = session_path(cfg)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"session": {
        "session": cfg.session, "git_revision": git_revision(), "command_line": " ".join(sys.argv),
        "host": socket.gethostname(), "pid": str(os.getpid()),
        "started_utc": dt.datetime.now(dt.UTC).isoformat(), "recorder_config": cfg.model_dump_json(),
        "namespace": getattr(getattr(bus, "cfg", None), "namespace", ""),
    }}
    parts = catalogue_specs(cfg.catalogue)
    if parts:
        meta[PARTS_METADATA] = {mid: json.dumps(spec, sort_keys=True) for mid, spec in parts.items()}
    fox_schemas, attachments = None, None
    if cfg.foxglove:
        fox_schemas, attachments = schema_specs(), [("robot.urdf", "application/xml", viewer_urdf().encode())]
    writer = McapSessionWriter(path, metadata=meta, queue_size=cfg.queue_size, flush_s=cfg.flush_s,
                               schemas=fox_schemas, attachments=attachments)
    fox = FoxgloveTap(writer, parts=parts) if cfg.foxglove else None
    log.info("recording %s to %s", cfg.keys, path)

    closing = threading.Event()

    def on_sample(s) -> None:
        if closing.is_set() and s.key.rsplit("/", 1)[-1] == "recorder":
            return  # the recorder's own logs and stop notice while its file closes cannot be in that file
        writer.put(s.key, s.schema, s.payload, s.stamp_ns)
        if fox is not None:
            fox.offer(s.key, s.schema, s.payload, s.stamp_ns)

    bus.subscribe_raw(cfg.keys, on_sample)

    asks: queue.Queue[str | None] = queue.Queue()
    alive_now: set[str] = set()

    def on_alive(service: str, alive: bool) -> None:
        (alive_now.add if alive else alive_now.discard)(service)
        msg = LivelinessChange(service=service, alive=alive)
        payload, now = msg.model_dump_json().encode(), time.time_ns()
        writer.put(f"binpick/alive/{service}", wire_name(LivelinessChange), payload, now)
        if fox is not None:
            fox.offer(f"binpick/alive/{service}", wire_name(LivelinessChange), payload, now)
        if alive and service not in ("router", "recorder"):
            asks.put(service)

    def ask_configs() -> None:  # not in the liveliness callback: a call from a Zenoh callback thread can block it
        while (service := asks.get()) is not None:
            try:
                c = bus.call(f"{service}/config", StatusRequest(), ServiceConfig, timeout_s=5)
                writer.add_metadata(f"config/{service}", {"config": c.config_json, "pid": str(c.pid),
                                                          "argv": " ".join(c.argv)})
            except BusError as exc:
                log.warning("no config from %s: %s", service, exc)

    threading.Thread(target=ask_configs, name="recorder-configs", daemon=True).start()
    bus.on_liveliness(on_alive, history=True)

    def status(_req: StatusRequest) -> RecorderStatus:
        st = writer.stats()
        return RecorderStatus(path=str(path.resolve()), written=st.written, dropped=st.dropped,
                              channels=st.channels, queued=st.queued)

    bus.serve("recorder/status", StatusRequest, status)

    def finish() -> None:
        asks.put(None)
        drain(bus, alive_now, cfg.drain_s)
        closing.set()
        if fox is not None:  # its last messages go to the writer before it drains
            writer.add_metadata("foxglove", fox.close())
        st = writer.close()
        log.info("recording finished: %s (%d messages, %d dropped)", path, st.written, st.dropped)

    return finish
