"""Messages of the path phase. Filled in by the path issue."""

from __future__ import annotations

__all__: list[str] = []
