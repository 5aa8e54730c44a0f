"""Every message on the bus. ``from common.messages import GraspRequest``.

``REGISTRY`` maps a model's wire name (``binpick.<ClassName>``) to its class; the recorder uses it to store the
pydantic JSON schema of each channel.
"""

from __future__ import annotations

from common.messages import base, cell, grasp, infra, path, recognition, sim
from common.messages.base import *  # noqa: F403
from common.messages.base import Message
from common.messages.cell import *  # noqa: F403
from common.messages.grasp import *  # noqa: F403
from common.messages.infra import *  # noqa: F403
from common.messages.path import *  # noqa: F403
from common.messages.recognition import *  # noqa: F403
from common.messages.sim import *  # noqa: F403

__all__ = sorted({*base.__all__, *cell.__all__, *grasp.__all__, *infra.__all__, *path.__all__,
                  *recognition.__all__, *sim.__all__, "REGISTRY", "register_message", "wire_name"})


def wire_name(cls: type[Message]) -> str:
    """The name a model travels under (Zenoh encoding schema, MCAP schema name)."""
    return f"binpick.{cls.__name__}"


def _collect() -> dict[str, type[Message]]:
    reg: dict[str, type[Message]] = {}
    for mod in (base, cell, grasp, infra, path, recognition, sim):
        for name in mod.__all__:
            obj = getattr(mod, name)
            if isinstance(obj, type) and issubclass(obj, Message) and obj.__module__ == mod.__name__:
                reg[wire_name(obj)] = obj
    return reg


REGISTRY: dict[str, type[Message]] = _collect()


def register_message(cls: type[Message]) -> type[Message]:
    """Add a model defined elsewhere (a plugin, a test) so the recorder stores its schema; usable as decorator."""
    REGISTRY[wire_name(cls)] = cls
    return cls
