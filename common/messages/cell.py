"""Messages of the cell phase. Filled in by the cell issue."""

from __future__ import annotations

__all__: list[str] = []
