"""Progress on long work (benches, clearing piles, writing scan sets): a tqdm bar on stderr when stderr is a
terminal, nothing otherwise, so logs, pipes and CI output hold only the results."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import IO, TypeVar

from tqdm import tqdm

__all__ = ["note", "on_terminal", "progress"]

T = TypeVar("T")


def on_terminal(stream: IO | None = None) -> bool:
    """Whether ``stream`` (default stderr) is a terminal."""
    stream = stream if stream is not None else sys.stderr
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


def progress(items: Iterable[T], desc: str, total: int | None = None, unit: str = "it",
             stream: IO | None = None) -> Iterator[T]:
    """``items``, with a bar named ``desc`` on ``stream`` (default stderr) while it is a terminal."""
    stream = stream if stream is not None else sys.stderr
    if not on_terminal(stream):
        yield from items
        return
    with tqdm(items, desc=desc, total=total, unit=unit, file=stream, leave=False, dynamic_ncols=True) as bar:
        yield from bar


def note(text: str, stream: IO | None = None) -> None:
    """A line above the bar on a terminal (a pile's result, say); nothing otherwise."""
    stream = stream if stream is not None else sys.stderr
    if on_terminal(stream):
        tqdm.write(text, file=stream)
