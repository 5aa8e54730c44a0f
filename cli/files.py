"""The files commands read: a missing, unreadable or wrong one is a one-line error naming it, before any work
starts (binpick info, view, replay)."""

from __future__ import annotations

import os
from pathlib import Path

from common.errors import ConfigError

__all__ = ["MCAP_MAGIC", "check_readable", "check_recording"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


def check_readable(path: str | Path, what: str = "file") -> Path:
    """``path`` if it is a readable file, else a ConfigError saying which of missing, a directory or unreadable."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"no {what} at '{p}'")
    if p.is_dir():
        raise ConfigError(f"'{p}' is a directory, not a {what}")
    if not os.access(p, os.R_OK):
        raise ConfigError(f"cannot read the {what} '{p}': permission denied")
    return p


def check_recording(path: str | Path) -> Path:
    """``path`` if it is a readable MCAP file (finished or not), else a ConfigError naming the problem."""
    p = check_readable(path, "recording")
    with p.open("rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise ConfigError(f"'{p}' is not an MCAP recording (it does not start with the MCAP magic bytes)")
    return p
