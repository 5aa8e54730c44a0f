"""binpick: start the cell, inspect recordings, run benchmarks. binpick COMMAND --help for each."""

from __future__ import annotations

import argparse
import importlib.metadata
import logging
import sys

from cli.bench import add_bench_parsers, cmd_bench
from cli.info import cmd_info
from cli.stack import add_catalogue_arguments, add_fleet_arguments, add_stack_arguments, cmd_down, cmd_status, cmd_up
from common.errors import BinpickError

__all__ = ["build_parser", "main", "version"]


def version() -> str:
    try:
        return importlib.metadata.version("binpick")
    except importlib.metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="binpick", description=__doc__)
    p.add_argument("--version", action="version", version=f"binpick {version()}")
    p.add_argument("--log-level", default="WARNING", help="log level of the command itself: DEBUG (also shows "
                   "tracebacks), INFO, WARNING (default), ERROR")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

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
    st.add_argument("--json", action="store_true", help="print one JSON object (running, services) on stdout")
    st.set_defaults(func=cmd_status)

    info = sub.add_parser("info", help="channels, counts, span, schemas and metadata of a recording")
    info.add_argument("file", help="the MCAP recording")
    info.add_argument("--recover", action="store_true", help="read an unfinished (crashed) file")
    info.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    info.set_defaults(func=cmd_info)

    from cli.credentials import add_credentials_parser
    from cli.demo import add_demo_parser
    from cli.paper import add_paper_parser
    from cli.part import add_part_parser
    from cli.replay import add_replay_parser
    from cli.scanset import add_scanset_parser
    from cli.scene import add_scene_parser
    from cli.view import add_view_parser
    add_demo_parser(sub)
    add_paper_parser(sub)
    add_credentials_parser(sub)
    add_part_parser(sub)
    add_scene_parser(sub)
    add_scanset_parser(sub)
    add_replay_parser(sub)
    add_view_parser(sub)
    add_bench_parsers(sub)
    return p


def one_line(text: str) -> str:
    """A message on one line (a validation error's lines joined by '; ')."""
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "bench":
            return cmd_bench(args)
        return int(args.func(args) or 0)
    except (BinpickError, OSError) as exc:  # user errors, and files that cannot be read or written
        if logging.getLogger().isEnabledFor(logging.DEBUG):
            raise
        if isinstance(exc, OSError) and exc.filename is not None:
            print(f"binpick: cannot use '{exc.filename}': {exc.strerror or exc}", file=sys.stderr)
        else:
            print(f"binpick: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
