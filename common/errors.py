"""One exception root for binpick; each error names the offending value and, where it helps, the alternatives."""

from __future__ import annotations

__all__ = [
    "BinpickError",
    "BusError",
    "CallTimeout",
    "ConfigError",
    "GeometryError",
    "InvalidPose",
    "RemoteError",
    "UnknownModel",
]


class BinpickError(Exception):
    """Root of every error binpick raises on purpose."""


class ConfigError(BinpickError):
    """A configuration file or flag is invalid."""


class BusError(BinpickError):
    """A bus operation failed."""


class CallTimeout(BusError):
    """An RPC got no reply in time. The message names the key and the services that were alive."""

    def __init__(self, key: str, timeout_s: float, alive: list[str]):
        self.key, self.timeout_s, self.alive = key, timeout_s, alive
        names = ", ".join(sorted(alive)) if alive else "none"
        super().__init__(f"no reply on '{key}' within {timeout_s:g} s; services alive: {names}")


class RemoteError(BusError):
    """The service answered with an error reply (a contract violation or a handler crash)."""

    def __init__(self, key: str, kind: str, message: str):
        self.key, self.kind, self.remote_message = key, kind, message
        super().__init__(f"error reply from '{key}' ({kind}): {message}")


class GeometryError(BinpickError):
    """Invalid geometric input (sizes, meshes, shapes)."""


class InvalidPose(GeometryError):
    """A pose or transform is not finite or not a rigid transform."""


class UnknownModel(GeometryError):
    """An object model id that the catalogue does not know."""

    def __init__(self, model_id: str, known: list[str]):
        self.model_id, self.known = model_id, known
        super().__init__(f"unknown model id '{model_id}'; known: {', '.join(sorted(known)) or 'none'}")
