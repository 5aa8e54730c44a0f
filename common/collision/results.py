"""Collision answers as small frozen values: every positive answer names what collided."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["CheckResult", "Collision"]


class Collision(NamedTuple):
    """One contact: the robot ``part`` (link or hand shape, e.g. "finger_left", "forearm_link_1") touched
    ``other``: "cloud" (then ``points`` is how many measured points [count] are inside the part), "table",
    a wall name, an object id, or another robot part for self-collision. ``kind`` is one of "cloud",
    "table", "obstacle", "self". ``time`` is the fraction [0, 1] along a swept motion at first contact
    (0 for static checks)."""

    part: str
    other: str
    kind: str
    points: int = 0
    time: float = 0.0

    def describe(self) -> str:
        what = f"cloud ({self.points} points)" if self.kind == "cloud" else self.other
        at = f" at t={self.time:.3f}" if self.time > 0 else ""
        return f"{self.part} hits {what}{at}"


class CheckResult(NamedTuple):
    """The answer of one check: ``collides`` and the ``hits`` that make it so (empty when free)."""

    collides: bool
    hits: tuple[Collision, ...] = ()

    @classmethod
    def free(cls) -> CheckResult:
        return cls(False, ())

    @classmethod
    def of(cls, hits: list[Collision] | tuple[Collision, ...]) -> CheckResult:
        return cls(bool(hits), tuple(hits))

    def describe(self) -> str:
        return "free" if not self.collides else "; ".join(h.describe() for h in self.hits)
