"""``binpick view FILE [-o out.rrd] [--png DIR]``: a recording as a Rerun recording, and PNG snapshots."""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_view_parser", "cmd_view"]


def add_view_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="convert a recording to a Rerun .rrd (and PNG snapshots)")
    p.add_argument("file")
    p.add_argument("-o", "--output", help="the .rrd to write (default: beside the MCAP)")
    p.add_argument("--png", metavar="DIR", help="also save PNG snapshots through a headless Rerun viewer")
    p.add_argument("--recover", action="store_true", help="read an unfinished (crashed) recording")
    p.add_argument("--cell", default="", help="one cell of a fleet's recording (cell0, cell1, ...): its own keys "
                   "and the shared workers' requests it made")
    p.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    from common.view import convert, snapshot

    st = convert(args.file, args.output, recover=True if args.recover else None,
                 progress=lambda n: print(f"  {n} messages", file=sys.stderr, flush=True), cell=args.cell)
    if args.cell and st.messages == 0:
        from common.errors import ConfigError

        raise ConfigError(f"no messages of cell '{args.cell}' in {args.file} (a fleet's cells are cell0, cell1, "
                          "...; a single cell's recording needs no --cell)")
    print(f"wrote {st.path}: {sum(st.drawn.values())} of {st.messages} messages drawn")
    for name, n in sorted(st.drawn.items()):
        print(f"  {name:<32} {n:>7}")
    if st.failed:
        print(f"  failed: {dict(st.failed)}", file=sys.stderr)
    if args.png:
        for p in snapshot(st.path, args.png, st.moments):
            print(f"snapshot {p}")
    print(f"open it with: rerun {st.path}")
    return 0
