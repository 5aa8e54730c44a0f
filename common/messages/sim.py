"""Messages of the sim phase. Filled in by the sim issue."""

from __future__ import annotations

__all__: list[str] = []
