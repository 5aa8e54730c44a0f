"""Clients of the live views, for tests, on loopback: a Rerun sink (the rerun CLI saving everything it is sent to
an .rrd) and a Foxglove WebSocket client that subscribes to every channel the server advertises and counts the
messages it receives per topic. Every wait is bounded; processes are ended by their PID."""

from __future__ import annotations

import base64
import json
import re
import signal
import socket
import struct
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from common.view.snapshot import rerun_executable

MESSAGE_DATA = 0x01  # the Foxglove WebSocket protocol's server binary opcode for a message


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


class RerunSink:
    """``rerun --save PATH --port PORT``: a gRPC server on 127.0.0.1 writing every message it gets to PATH."""

    def __init__(self, path: Path, port: int, timeout_s: float = 30.0):
        self.path, self.port = Path(path), port
        self.proc = subprocess.Popen([rerun_executable(), "--save", str(self.path), "--bind", "127.0.0.1", "--port",
                                      str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout_s
        while not _port_open(port):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"the rerun sink did not listen on 127.0.0.1:{port}")
            time.sleep(0.1)

    @property
    def url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.port}/proxy"

    def stop(self, timeout_s: float = 20.0) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # it finishes the .rrd on Ctrl-C
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


class FoxgloveClient(threading.Thread):
    """Connects to ws://127.0.0.1:PORT (retrying until ``timeout_s``), subscribes to every advertised channel and
    counts messages per topic; keeps each topic's advertised channel and last payload."""

    def __init__(self, port: int, timeout_s: float = 120.0):
        super().__init__(name="foxglove-client", daemon=True)
        self.port, self.timeout_s = port, timeout_s
        self.counts: Counter[str] = Counter()
        self.channels: dict[str, dict] = {}  # topic -> the advertised channel
        self.last: dict[str, bytes] = {}
        self.server_info: dict = {}
        self.error: str | None = None
        self.refused: Counter[int] = Counter()  # channel id -> subscriptions the server refused
        self._halt = threading.Event()

    def stop(self, timeout_s: float = 20.0) -> None:
        self._halt.set()
        self.join(timeout_s)

    def schema(self, topic: str) -> bytes:
        """The advertised schema of ``topic``'s channel (base64-decoded for binary encodings)."""
        ch = self.channels[topic]
        return base64.b64decode(ch["schema"]) if ch.get("schemaEncoding") == "protobuf" else ch["schema"].encode()

    def run(self) -> None:
        deadline = time.monotonic() + self.timeout_s
        while not _port_open(self.port):
            if self._halt.is_set() or time.monotonic() > deadline:
                self.error = f"nothing listened on 127.0.0.1:{self.port}"
                return
            time.sleep(0.1)
        by_sub: dict[int, str] = {}
        try:
            with connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                         open_timeout=10, max_size=None) as ws:
                while not self._halt.is_set() and time.monotonic() < deadline:
                    try:
                        m = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    if isinstance(m, str):
                        self._control(ws, json.loads(m), by_sub)
                    elif m[0] == MESSAGE_DATA:
                        sub, _log_time = struct.unpack_from("<IQ", m, 1)
                        topic = by_sub.get(sub, "?")
                        self.counts[topic] += 1
                        self.last[topic] = bytes(m[13:])
        except ConnectionClosed:
            pass  # the server stopped: what arrived is counted

    def _control(self, ws, msg: dict, by_sub: dict[int, str]) -> None:
        if msg.get("op") == "serverInfo":
            self.server_info = msg
        elif msg.get("op") == "status" and (m := re.match(r"Unknown channel ID: (\d+)", msg.get("message", ""))):
            # foxglove-sdk 0.30 can refuse a subscription sent right after a new channel's advertisement: again
            cid = int(m.group(1))
            self.refused[cid] += 1
            sub = next((s for s, t in by_sub.items() if self.channels.get(t, {}).get("id") == cid), None)
            if sub is not None and self.refused[cid] <= 5:
                time.sleep(0.05 * self.refused[cid])
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub, "channelId": cid}]}))
        elif msg.get("op") == "advertise":
            subs = []
            for ch in msg["channels"]:
                sub = len(by_sub) + 1
                self.channels[ch["topic"]] = ch
                by_sub[sub] = ch["topic"]
                subs.append({"id": sub, "channelId": ch["id"]})
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
