"""Progress bars: drawn on a terminal, silent on a pipe or file (logs keep only the results)."""

from __future__ import annotations

import fcntl
import io
import os
import struct
import termios

from common.progress import note, on_terminal, progress


def test_silent_when_not_a_terminal():
    out = io.StringIO()
    assert list(progress(range(5), "work", stream=out)) == [0, 1, 2, 3, 4]
    note("pile 1 done", stream=out)
    assert out.getvalue() == "" and not on_terminal(out)


def test_a_bar_and_notes_on_a_terminal():
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a new pty is 0 columns wide
    with os.fdopen(slave, "w") as term:
        assert on_terminal(term)
        assert list(progress(range(3), "clearing piles", unit="pile", stream=term)) == [0, 1, 2]
        note("pile 1/3: picked 10/10", stream=term)
        term.flush()
        shown = b""
        while True:  # the pty holds what was written; read it without blocking once it is drained
            os.set_blocking(master, False)
            try:
                chunk = os.read(master, 65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            shown += chunk
    os.close(master)
    text = shown.decode(errors="replace")
    assert "clearing piles" in text and "/3" in text and "pile 1/3: picked 10/10" in text
