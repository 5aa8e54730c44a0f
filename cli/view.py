"""binpick view FILE [-o out.rrd] [--png DIR] [--json]: a recording as a Rerun recording, and PNG snapshots."""

from __future__ import annotations

import argparse
import json
import sys

from common.errors import ConfigError

__all__ = ["add_view_parser", "cmd_view"]


def add_view_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="convert a recording to a Rerun .rrd (and PNG snapshots)")
    p.add_argument("file", nargs="?", help="the MCAP recording to convert")
    p.add_argument("-o", "--output", help="the .rrd to write (default: beside the MCAP)")
    p.add_argument("--png", metavar="DIR", help="also save PNG snapshots through a headless Rerun viewer")
    p.add_argument("--recover", action="store_true", help="read an unfinished (crashed) recording")
    p.add_argument("--json", action="store_true", help="print one JSON object (the .rrd, what was drawn) on stdout")
    p.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    if not args.file:
        raise ConfigError("give a recording FILE to convert")
    from cli.files import check_recording
    from common.view import convert, snapshot

    check_recording(args.file)
    st = convert(args.file, args.output, recover=True if args.recover else None,
                 progress=None if args.json else lambda n: print(f"  {n} messages", file=sys.stderr, flush=True))
    shots = [str(p) for p in snapshot(st.path, args.png, st.moments)] if args.png else []
    if args.json:
        print(json.dumps({"rrd": st.path, "messages": st.messages, "drawn": dict(st.drawn),
                          "failed": dict(st.failed), "snapshots": shots}))
        return 0
    print(f"wrote {st.path}: {sum(st.drawn.values())} of {st.messages} messages drawn")
    for name, n in sorted(st.drawn.items()):
        print(f"  {name:<32} {n:>7}")
    if st.failed:
        print(f"  failed: {dict(st.failed)}", file=sys.stderr)
    for p in shots:
        print(f"snapshot {p}")
    print(f"open it with: rerun {st.path}")
    return 0
