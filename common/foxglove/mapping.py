"""Binpick messages -> Foxglove messages. Each message type has one mapping function, registered with
``@fox_mapper("binpick.<Model>")``: ``fn(msg, ctx) -> [(topic, message), ...]`` where ``msg`` is the validated
pydantic message, ``ctx`` a ``FoxContext`` (the message's stamp, and state kept between messages such as which
entities are shown), and each ``message`` a ``foxglove.messages`` value (protobuf, Foxglove's own schema).

``FoxgloveMapper.map(topic, schema_name, payload, log_time_ns)`` runs the mapping of one recorded or live
sample and returns ``FoxMessage`` values (topic, schema, encoded bytes) for a writer or a server. Pure: no I/O.
"""

from __future__ import annotations

import importlib
import json
import logging
from collections.abc import Callable
from functools import cache
from typing import Any, NamedTuple

import foxglove

from common.fleet_keys import cell_of
from common.messages import REGISTRY

__all__ = ["MAPPERS", "ROBOT_DESCRIPTION_TOPIC", "FoxContext", "FoxMessage", "FoxgloveMapper", "SchemaSpec",
           "fox_mapper", "schema_specs"]

log = logging.getLogger(__name__)
MAPPERS: dict[str, Callable[[Any, FoxContext], list[tuple[str, Any]]]] = {}
_MAPPING_MODULES = ("common.foxglove.map_infra", "common.foxglove.map_sim", "common.foxglove.map_recognition",
                    "common.foxglove.map_grasp", "common.foxglove.map_path", "common.foxglove.map_cell")
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
"""The topic Foxglove's 3D panel loads a URDF from (its messages: ``{"data": <URDF XML>}``)."""

# std_msgs/String as Foxglove's URDF layer expects it on /robot_description: ROS's type, written as JSON
_STRING_SCHEMA = foxglove.Schema(name="std_msgs/String", encoding="jsonschema", data=json.dumps(
    {"title": "std_msgs/String", "type": "object", "properties": {"data": {"type": "string"}},
     "required": ["data"]}).encode())


class SchemaSpec(NamedTuple):
    """How a channel of one schema is written: the schema record and the messages' encoding."""

    name: str
    encoding: str  # the schema's encoding: "protobuf" (a FileDescriptorSet) or "jsonschema"
    data: bytes
    message_encoding: str  # "protobuf" or "json"


class FoxMessage(NamedTuple):
    topic: str
    schema: SchemaSpec
    data: bytes
    log_time_ns: int


class FoxContext:
    """What mappings share while one recording or live stream is mapped."""

    def __init__(self) -> None:
        self.topic = ""
        self.stamp_ns = 0
        self.state: dict[str, Any] = {}


def fox_mapper(schema_name: str):
    """Register the mapping function of one message type."""
    def deco(fn):
        MAPPERS[schema_name] = fn
        return fn
    return deco


def _load_mappings() -> None:
    for mod in _MAPPING_MODULES:
        importlib.import_module(mod)


@cache
def _spec_of(cls: type) -> SchemaSpec:
    s = cls.get_schema()
    return SchemaSpec(s.name, s.encoding, bytes(s.data), "protobuf")


def schema_specs() -> dict[str, SchemaSpec]:
    """Every schema the mappings write, by name: Foxglove's protobuf schemas and std_msgs/String (the URDF)."""
    from foxglove.messages import FrameTransforms, Log, PointCloud, SceneUpdate

    out = {s.name: s for s in (_spec_of(c) for c in (PointCloud, FrameTransforms, SceneUpdate, Log))}
    out[_STRING_SCHEMA.name] = SchemaSpec(_STRING_SCHEMA.name, _STRING_SCHEMA.encoding, bytes(_STRING_SCHEMA.data),
                                          "json")
    return out


class FoxgloveMapper:
    """Maps one stream of binpick samples (a recording, or the live bus) into Foxglove messages."""

    def __init__(self, parts: dict[str, dict] | None = None) -> None:
        """``parts``: model id -> spec of the parts the stream's ids name (a recording's ``binpick.parts``
        metadata); the specs recognition requests carry are added as they come."""
        _load_mappings()
        self._parts = dict(parts or {})
        self.ctx = self._context()
        self._cells: dict[str, FoxContext] = {}
        self.mapped = 0
        self.failed = 0

    def _context(self) -> FoxContext:
        ctx = FoxContext()
        ctx.state["models"] = dict(self._parts)
        return ctx

    @staticmethod
    def wants(schema_name: str) -> bool:
        """Whether samples of ``schema_name`` have a mapping (cheap: decide before decoding)."""
        _load_mappings()
        return schema_name in MAPPERS

    def robot_description(self, log_time_ns: int) -> FoxMessage:
        """The robot's URDF (visuals from ``common.robot``, links named as the transforms on /tf)."""
        from common.foxglove.robot import viewer_urdf

        spec = schema_specs()[_STRING_SCHEMA.name]
        return FoxMessage(ROBOT_DESCRIPTION_TOPIC, spec, json.dumps({"data": viewer_urdf()}).encode(), log_time_ns)

    def map(self, topic: str, schema_name: str, payload: bytes, log_time_ns: int) -> list[FoxMessage]:
        """The Foxglove messages of one sample ([] when it has no mapping or is not valid)."""
        fn, cls = MAPPERS.get(schema_name), REGISTRY.get(schema_name)
        if fn is None or cls is None:
            return []
        try:
            msg = cls.model_validate_json(payload)
        except ValueError:
            self.failed += 1
            return []
        # a fleet's cell (common.fleet_keys): its own state, its channels under /<cell>/ (/cell0/tf, ...)
        cell = cell_of(topic, payload)
        ctx = (self._cells[cell] if cell in self._cells else self._cells.setdefault(cell, self._context())
               ) if cell else self.ctx
        ctx.topic = topic
        ctx.stamp_ns = getattr(msg, "stamp_ns", 0) or log_time_ns
        head = f"/{cell}" if cell else ""
        try:
            out = [FoxMessage(head + t, _spec_of(type(m)), m.encode(), log_time_ns) for t, m in fn(msg, ctx)]
        except Exception:
            log.exception("could not map %s on %s to Foxglove", schema_name, topic)
            self.failed += 1
            return []
        self.mapped += 1
        return out
