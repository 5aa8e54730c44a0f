"""Messages of the recognition phase. Filled in by the recognition issue."""

from __future__ import annotations

__all__: list[str] = []
