"""A live stack over the Foxglove WebSocket protocol (foxglove-sdk's server, on 127.0.0.1 only): the Foxglove
channels the mappings make (``common.foxglove``) and the binpick JSON channels beside them, as a recording holds
them, plus the URDF on /robot_description. A client that subscribes to a channel first gets its last message
again (the URDF, the cell, the last scan...), so a viewer opened mid-session sees the scene at once.

Two races in foxglove-sdk 0.30's server shape this: a subscription sent right after a channel's advertisement
can be refused ("Unknown channel ID"), so the 3-D channels are all created at start (a client that connects
gets them in its first advertisement); and ``on_subscribe`` can run before the client's sink is registered
(foxglove-sdk pull request 533), so the last message is sent again a moment later."""

from __future__ import annotations

import json
import logging
import threading
import time
from functools import cache

import foxglove

from common.foxglove.mapping import FoxgloveMapper, FoxMessage, SchemaSpec, schema_specs
from common.messages import REGISTRY

__all__ = ["FoxgloveLive"]

log = logging.getLogger(__name__)
REPLAY_DELAY_S = 0.25  # after a subscription, before its channel's last message is sent again (see above)
STATIC_TOPICS = {"/robot_description": "std_msgs/String", "/tf": "foxglove.FrameTransforms", "/log": "foxglove.Log",
                 **{f"/scan/{v}": "foxglove.PointCloud" for v in ("front", "up", "left", "right")},
                 "/recognition/merged": "foxglove.PointCloud",
                 **{f"/scene/{s}": "foxglove.SceneUpdate" for s in ("cell", "fitted", "grasps", "path", "truth",
                                                                     "scan")}}
"""The Foxglove channels the mappings write (the sim's default views), created before any client connects."""


@cache
def _binpick_schema(schema_name: str) -> SchemaSpec | None:
    """A binpick message's channel as the recorder writes it (its JSON schema); None: schema-less JSON."""
    cls = REGISTRY.get(schema_name)
    if cls is None:
        return None
    return SchemaSpec(schema_name, "jsonschema", json.dumps(cls.model_json_schema()).encode(), "json")


class _Listener(foxglove.websocket.ServerListener):
    def __init__(self, live: FoxgloveLive):
        self._live = live

    def on_subscribe(self, client, channel) -> None:
        threading.Timer(REPLAY_DELAY_S, self._live.replay_last, args=(channel.topic,)).start()


class FoxgloveLive:
    """``feed(topic, schema_name, payload, log_time_ns)`` from one thread; ``stop()`` closes the server."""

    def __init__(self, port: int = 8765, name: str = "binpick"):
        self._ctx = foxglove.Context()
        self._channels: dict[str, foxglove.Channel] = {}
        self._last: dict[str, tuple[bytes, int]] = {}
        self._lock = threading.Lock()
        self._mapper = FoxgloveMapper()
        # a client that falls behind loses its oldest messages beyond the backlog: the SDK's default of 1024 is
        # under one pick's joint states and transforms, which would crowd out the scans in between
        self._server = foxglove.start_server(name=name, host="127.0.0.1", port=port, context=self._ctx,
                                             server_listener=_Listener(self), message_backlog_size=20_000)
        self.port = self._server.port
        self.sent = 0
        specs = schema_specs()
        for topic, schema in STATIC_TOPICS.items():
            self._channel(topic, specs[schema])
        self._log(self._mapper.robot_description(time.time_ns()))

    def _channel(self, topic: str, spec: SchemaSpec | None) -> foxglove.Channel:
        ch = self._channels.get(topic)
        if ch is None:
            schema = None if spec is None else foxglove.Schema(name=spec.name, encoding=spec.encoding,
                                                                data=spec.data)
            ch = foxglove.Channel(topic, schema=schema, message_encoding=spec.message_encoding if spec else "json",
                                  context=self._ctx)
            self._channels[topic] = ch
        return ch

    def _send(self, topic: str, spec: SchemaSpec | None, data: bytes, log_time_ns: int) -> None:
        with self._lock:
            ch = self._channel(topic, spec)
            self._last[topic] = (data, log_time_ns)
        ch.log(data, log_time=log_time_ns)
        self.sent += 1

    def _log(self, m: FoxMessage) -> None:
        self._send(m.topic, m.schema, m.data, m.log_time_ns)

    def feed(self, topic: str, schema_name: str, payload: bytes, log_time_ns: int) -> None:
        """Serve one bus sample as it is (a binpick JSON channel) and as its Foxglove messages."""
        self._send(topic, _binpick_schema(schema_name), payload, log_time_ns)
        for m in self._mapper.map(topic, schema_name, payload, log_time_ns):
            self._log(m)

    def replay_last(self, topic: str) -> None:
        """Log ``topic``'s last message again (called when a client subscribes)."""
        with self._lock:
            ch, last = self._channels.get(topic), self._last.get(topic)
        if ch is not None and last is not None:
            ch.log(last[0], log_time=last[1])

    def stop(self) -> None:
        self._server.stop()
