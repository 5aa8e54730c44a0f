"""Private files: written atomically with mode 0600 in directories of mode 0700, refused when others can read
them (as ssh refuses a readable key)."""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

from common.errors import ConfigError

__all__ = ["check_private", "private_dir", "write_private"]


def write_private(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` with mode 0600, atomically (a reader never sees half a file)."""
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def private_dir(path: Path) -> Path:
    """``path`` as a directory only its owner can enter (created if missing)."""
    path.mkdir(parents=True, exist_ok=True, mode=0o700)
    os.chmod(path, 0o700)
    return path


def check_private(path: Path) -> None:
    """Refuse a secret that others than its owner can read."""
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise ConfigError(f"cannot read '{path}': {exc}. Generate credentials with `binpick up` or "
                          "`binpick credentials rotate`") from exc
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(f"'{path}' is readable by others (mode {stat.filemode(mode)}); "
                          f"`chmod 600 {path}` (or `binpick credentials rotate`)")
