"""Messages of the grasp phase. Filled in by the grasp issue."""

from __future__ import annotations

__all__: list[str] = []
