"""Message base types: frozen pydantic models, float32 arrays as standard base64, poses with stated conventions.

Conventions
- Units are in field names (``_m``, ``_rad``, ``_ns``, ``_mm``); frames are in transform names
  (``T_base_object`` maps object coordinates into the robot base frame).
- ``Pose``: position in metres, orientation as a unit quaternion in (w, x, y, z) order.
- Arrays (point clouds, normals, trajectories) travel as ``{"shape": [...], "data": "<standard base64>"}``
  of little-endian float32, never as JSON float lists (about 15x slower to encode and parse).
"""

from __future__ import annotations

import base64
import binascii
import math
import time
import uuid
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, GetCoreSchemaHandler, GetJsonSchemaHandler, field_validator
from pydantic_core import core_schema

__all__ = [
    "Float32Array",
    "Message",
    "Part",
    "Pose",
    "Reply",
    "Request",
    "new_request_id",
    "now_ns",
]


def now_ns() -> int:
    """Wall-clock time [ns since the Unix epoch]."""
    return time.time_ns()


def new_request_id() -> str:
    return uuid.uuid4().hex


class _Float32ArrayType:
    """Pydantic adapter: a numpy float32 array in Python, ``{"shape", "data"}`` with base64 data in JSON."""

    def __init__(self, cols: int | None = None):
        self.cols = cols

    def _coerce(self, value: Any) -> np.ndarray:
        if isinstance(value, dict):
            try:
                shape = tuple(int(s) for s in value["shape"])
                raw = base64.b64decode(value["data"], validate=True)
            except (KeyError, TypeError, ValueError, binascii.Error) as exc:
                raise ValueError(f"float32 array must be {{'shape': [...], 'data': base64}}: {exc}") from exc
            n = math.prod(shape)
            if len(raw) != 4 * n:
                raise ValueError(f"float32 array of shape {list(shape)} needs {4 * n} bytes, got {len(raw)}")
            arr = np.frombuffer(raw, dtype="<f4").reshape(shape)
        else:
            arr = np.asarray(value, dtype=np.float32)
        if self.cols is not None:
            if arr.size == 0:
                arr = arr.reshape(0, self.cols)
            if arr.ndim != 2 or arr.shape[1] != self.cols:
                raise ValueError(f"expected an (N, {self.cols}) array, got shape {list(arr.shape)}")
        arr = np.ascontiguousarray(arr, dtype=np.float32)
        finite = np.isfinite(arr)
        if not finite.all():
            where = np.argwhere(~finite)[0].tolist()
            raise ValueError(f"float32 array holds {int((~finite).sum())} non-finite values (NaN or Inf), the "
                             f"first at index {where}")
        arr.setflags(write=False)
        return arr

    @staticmethod
    def _to_json(arr: np.ndarray) -> dict:
        a = np.ascontiguousarray(arr, dtype="<f4")
        return {"shape": list(a.shape), "data": base64.b64encode(a.tobytes()).decode("ascii")}

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler):
        return core_schema.no_info_plain_validator_function(
            self._coerce,
            serialization=core_schema.plain_serializer_function_ser_schema(
                self._to_json, when_used="json"
            ),
        )

    def __get_pydantic_json_schema__(self, schema: Any, handler: GetJsonSchemaHandler) -> dict:
        shape: dict = {"type": "array", "items": {"type": "integer", "minimum": 0}}
        if self.cols is not None:
            shape.update(minItems=2, maxItems=2)
        desc = "little-endian float32, row-major"
        if self.cols is not None:
            desc += f", shape (N, {self.cols})"
        return {
            "type": "object",
            "properties": {
                "shape": shape,
                "data": {"type": "string", "contentEncoding": "base64", "description": desc},
            },
            "required": ["shape", "data"],
            "additionalProperties": False,
        }


def Float32Array(cols: int | None = None) -> Any:
    """Annotated numpy float32 array type; ``Float32Array(3)`` is an (N, 3) point array."""
    return Annotated[np.ndarray, _Float32ArrayType(cols)]


class Part(BaseModel):
    """A nested value of a message (no stamp of its own): frozen, no unknown fields, no NaN or Inf."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False)


class Message(BaseModel):
    """Root of every message on the bus: frozen, no unknown fields, no NaN or Inf (a float field refuses them,
    as ``Float32Array`` does), stamped."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False)

    stamp_ns: int = Field(default_factory=now_ns, ge=0, description="creation time [ns since the Unix epoch]")


class Request(Message):
    """An RPC request; its reply carries the same ``request_id``."""

    request_id: str = Field(default_factory=new_request_id, min_length=1, max_length=128)


class Reply(Message):
    """An RPC reply. Expected failures are values: ``ok=False`` with a ``reason``, never exceptions."""

    request_id: str = Field(default="", max_length=128)
    ok: bool = True
    reason: str = ""


class Pose(BaseModel):
    """A rigid transform: position [m] and unit quaternion in (w, x, y, z) order.

    ``T_a_b`` named fields map coordinates in frame b into frame a.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @field_validator("position_m")
    @classmethod
    def _finite_position(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError(f"position_m must be finite, got {list(v)}")
        return v

    @field_validator("quat_wxyz")
    @classmethod
    def _unit_quaternion(cls, q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        if not all(math.isfinite(x) for x in q):
            raise ValueError(f"quat_wxyz must be finite, got {list(q)}")
        n = math.sqrt(sum(x * x for x in q))
        if not 0.9 < n < 1.1:
            raise ValueError(f"quat_wxyz must be a unit quaternion, got norm {n:.4g}")
        w, x, y, z = (c / n for c in q)
        if w < 0:  # canonical hemisphere: a pose has one wire form
            w, x, y, z = -w, -x, -y, -z
        return (w, x, y, z)

    @classmethod
    def identity(cls) -> Pose:
        return cls()

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Pose:
        """From a 4x4 homogeneous transform (rotation must be orthonormal)."""
        from common.se3 import matrix_to_quat_wxyz, validate_transform

        T = validate_transform(T)
        return cls(position_m=tuple(float(x) for x in T[:3, 3]),
                   quat_wxyz=tuple(float(x) for x in matrix_to_quat_wxyz(T[:3, :3])))

    def to_matrix(self) -> np.ndarray:
        """As a 4x4 float64 homogeneous transform."""
        from common.se3 import quat_wxyz_to_matrix

        T = np.eye(4)
        T[:3, :3] = quat_wxyz_to_matrix(np.asarray(self.quat_wxyz))
        T[:3, 3] = self.position_m
        return T
