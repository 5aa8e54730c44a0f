"""``binpick replay FILE --drive SERVICE``: re-drive one live service with its recorded requests, as the operator.

Republishing a whole recording (``common.replay.republish``) is refused on a stack: every key has one owner
that alone may write it (docs/SECURITY.md)."""

from __future__ import annotations

import argparse
import json
import sys

from cli.files import check_recording
from cli.stack import add_stack_arguments, bus_for
from common.errors import BinpickError
from common.replay import drive_service

__all__ = ["add_replay_parser", "cmd_replay"]


def add_replay_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="republish a recording, or re-drive one live service and diff its replies")
    p.add_argument("file")
    p.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast, 0 = no waiting)")
    p.add_argument("--keys", help="regular expression: only channels whose key matches")
    p.add_argument("--drive", metavar="SERVICE",
                   help="send the recorded requests of SERVICE to the live one and diff the replies")
    p.add_argument("--timeout", type=float, default=120.0, help="per request [s] (with --drive)")
    p.add_argument("--json", action="store_true", help="with --drive: one JSON object of results")
    add_stack_arguments(p)
    p.set_defaults(func=cmd_replay)


def cmd_replay(args: argparse.Namespace) -> int:
    from common.bus import Bus

    check_recording(args.file)
    if not args.drive:
        # every recorded key has one owner that alone may write it (docs/SECURITY.md): a republished sample would
        # be a foreign writer, and the router drops it
        raise BinpickError("republishing a recording would write as its services, which the stack's access "
                           "control allows only them; look at it with `binpick view FILE`, or re-run one "
                           "service on its recorded requests with `binpick replay FILE --drive SERVICE`")
    with Bus(bus_for(args, "operator"), "replay") as bus:
        bus.wait_alive([args.drive], timeout_s=30)
        results = list(drive_service(bus, args.file, args.drive, args.timeout,
                                     progress=lambda i, n: print(f"  {i}/{n}", file=sys.stderr, flush=True)))
    same = sum(r.identical for r in results)
    if args.json:
        print(json.dumps({"service": args.drive, "requests": len(results), "identical": same,
                          "results": [r._asdict() for r in results]}))
    else:
        for r in results:
            mark = "identical" if r.identical else f"{len(r.differences)} field(s) changed"
            print(f"{r.verb:<12} {r.request_id[:12]}  recorded {r.recorded_ms:8.1f} ms  live {r.live_ms:8.1f} ms"
                  f"  {mark}")
            for d in r.differences[:20]:
                print(f"    {d}")
        print(f"{same}/{len(results)} replies of {args.drive} identical to the recording")
    if not results:
        print(f"no recorded requests of '{args.drive}' in {args.file}", file=sys.stderr)
        return 1
    return 0 if same == len(results) else 1
