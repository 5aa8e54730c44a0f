"""``binpick``: start the cell, inspect recordings, run benchmarks. ``binpick <command> --help`` for each."""

from __future__ import annotations

import argparse
import logging
import sys

from cli.bench import add_bench_parsers, cmd_bench
from cli.info import cmd_info
from cli.stack import add_catalogue_arguments, add_fleet_arguments, add_stack_arguments, cmd_down, cmd_status, cmd_up
from common.errors import BinpickError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="binpick", description=__doc__)
    p.add_argument("--log-level", default="WARNING")
    sub = p.add_subparsers(dest="command", required=True)

    up = sub.add_parser("up", help="start every service under supervisord and wait until all are alive")
    add_stack_arguments(up)
    add_catalogue_arguments(up)
    up.add_argument("--session", default="session", help="recording name suffix")
    up.add_argument("--recordings", default="recordings", help="directory for MCAP files")
    up.add_argument("--timeout", type=float, default=60.0, help="liveliness wait [s]")
    add_fleet_arguments(up)
    up.set_defaults(func=cmd_up)

    down = sub.add_parser("down", help="stop the services (the recorder finishes its file)")
    add_stack_arguments(down)
    down.set_defaults(func=cmd_down)

    st = sub.add_parser("status", help="process states and liveliness")
    add_stack_arguments(st)
    st.set_defaults(func=cmd_status)

    info = sub.add_parser("info", help="channels, counts, span, schemas and metadata of a recording")
    info.add_argument("file")
    info.add_argument("--recover", action="store_true", help="read an unfinished (crashed) file")
    info.add_argument("--json", action="store_true")
    info.set_defaults(func=cmd_info)

    from cli.credentials import add_credentials_parser
    from cli.demo import add_demo_parser
    from cli.paper import add_paper_parser
    from cli.replay import add_replay_parser
    from cli.scanset import add_scanset_parser
    from cli.scene import add_scene_parser
    from cli.view import add_view_parser
    add_demo_parser(sub)
    add_paper_parser(sub)
    add_credentials_parser(sub)
    add_scene_parser(sub)
    add_scanset_parser(sub)
    add_replay_parser(sub)
    add_view_parser(sub)
    add_bench_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "bench":
            return cmd_bench(args)
        return int(args.func(args) or 0)
    except BinpickError as exc:
        print(f"binpick: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
