"""``binpick demo``: the main job. Today: bring the stack up, show it alive, record, stop, summarise the file.
(The pick cell issue turns this into the full paper demo.)"""

from __future__ import annotations

import argparse
import sys
import time

from common.cli.info import render_summary
from common.cli.stack import add_stack_arguments, bus_for, spec_from_args, status_table, wait_stack_alive
from common.messages.infra import RecorderStatus, StatusRequest
from common.recording import read_summary
from common.supervisor import Supervisor

__all__ = ["add_demo_parser", "cmd_demo"]


def add_demo_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the demo cell on its embedded default scene")
    add_stack_arguments(p)
    p.add_argument("--recordings", default="recordings")
    p.add_argument("--timeout", type=float, default=60.0)
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    from common.bus import Bus

    sup = Supervisor(args.run_dir)
    spec = spec_from_args(args, session="demo")
    print(f"[1/3] starting {', '.join(spec.services)} under supervisord", file=sys.stderr, flush=True)
    sup.start(spec)
    try:
        with Bus(bus_for(args), "demo") as bus:
            alive = wait_stack_alive(bus, sup, spec.services, args.timeout)
            print(status_table(sup, alive))
            status = bus.call("recorder/status", StatusRequest(), RecorderStatus, timeout_s=5)
            print(f"[2/3] recording to {status.path}", file=sys.stderr, flush=True)
            time.sleep(0.5)
    finally:
        print("[3/3] stopping", file=sys.stderr, flush=True)
        sup.stop()
    print(render_summary(read_summary(status.path)))
    return 0
