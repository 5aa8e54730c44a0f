"""binpick demo (the main job: the paper's scene) and binpick run --scene FILE [--record PATH].

Starts every service under supervisord, has the cell clear the scene, prints a row per pick attempt and a
summary (or, with --json, the session's reply as one JSON object), stops everything (the recorder finishes the
MCAP) and writes a Rerun .rrd beside the MCAP.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cli.stack import add_stack_arguments, bus_for, spec_from_args, status_table, wait_stack_alive
from common.messages.cell import CellEvent, RunReply, RunRequest
from common.messages.infra import RecorderStatus, StatusRequest
from common.supervisor import Supervisor

__all__ = ["add_demo_parser", "cmd_demo"]


def _common(p: argparse.ArgumentParser) -> None:
    add_stack_arguments(p)
    p.add_argument("--recordings", default="recordings", help="directory for the MCAP and .rrd")
    p.add_argument("--timeout", type=float, default=90.0, help="wait for the services to come up [s]")
    p.add_argument("--session-timeout", type=float, default=1800.0, help="bound on the whole session [s]")
    p.add_argument("--max-cycles", type=int, default=None, help="bound on scan-recognise cycles")
    p.add_argument("--no-view", action="store_true", help="skip the .rrd conversion")
    p.add_argument("--json", action="store_true", help="print one JSON object (the session's reply, the "
                   "recording, the .rrd) on stdout instead of the table")


def add_demo_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: clear the paper's scene (three cylinders, one across two)")
    _common(p)
    p.set_defaults(func=cmd_demo, scene=None, record=None, session="demo")
    r = sub.add_parser("run", help="clear any scene spec (JSON, see binpick scene)")
    r.add_argument("--scene", required=True, help="a SceneSpec JSON file")
    r.add_argument("--record", help="write the MCAP to this path (default recordings/<stamp>_<session>.mcap)")
    r.add_argument("--session", default="run", help="session name")
    _common(r)
    r.set_defaults(func=cmd_demo)


def _progress(ev: CellEvent) -> None:
    if ev.kind == "phase":
        line = f"  cycle {ev.cycle}: {ev.phase:<10} {ev.duration_s:6.2f} s {'' if ev.ok else 'FAILED ' + ev.message}"
    elif ev.kind == "pick_result" and ev.pick:
        line = f"  cycle {ev.cycle}: {ev.pick.object_id} {ev.pick.model_id}: {ev.pick.result} {ev.pick.reason}"
    elif ev.kind in ("target", "service_wait", "session_end"):
        line = f"  cycle {ev.cycle}: {ev.kind}: {ev.message}"
    else:
        return
    print(line, file=sys.stderr, flush=True)


def cmd_demo(args: argparse.Namespace) -> int:
    from common.bus import Bus
    from services.cell.table import render_session
    from sim.scene import load_scene

    scene = load_scene(args.scene) if args.scene else None
    sup = Supervisor(args.run_dir)
    spec = spec_from_args(args, session=args.session)
    if args.record:
        spec = spec._replace(configs={"recorder": {"path": str(Path(args.record).resolve())}})
    print(f"[1/4] starting {', '.join(spec.services)} under supervisord (logs in {sup.run_dir / 'logs'})",
          file=sys.stderr, flush=True)
    sup.start(spec)
    reply: RunReply | None = None
    try:
        with Bus(bus_for(args), "demo") as bus:
            alive = wait_stack_alive(bus, sup, spec.services, args.timeout)
            print(status_table(sup, alive), file=sys.stderr)
            status = bus.call("recorder/status", StatusRequest(), RecorderStatus, timeout_s=10)
            print(f"[2/4] recording to {status.path}", file=sys.stderr, flush=True)
            print(f"[3/4] clearing scene '{scene.name if scene else 'paper'}'", file=sys.stderr, flush=True)
            bus.subscribe("cell/event", CellEvent, _progress)
            reply = bus.call("cell/run", RunRequest(scene=scene, session=args.session, max_cycles=args.max_cycles),
                             RunReply, timeout_s=args.session_timeout)
    finally:
        print("[4/4] stopping the services", file=sys.stderr, flush=True)
        sup.stop()
    rrd = None
    if not args.no_view:
        from common.view import convert

        rrd = convert(status.path).path
    if args.json:
        print(json.dumps({"recording": status.path, "rrd": rrd, "run": json.loads(reply.model_dump_json())}))
    else:
        print(render_session(reply))
        print(f"\nrecording: {status.path}")
        if rrd:
            print(f"rerun view: {rrd}  (open with: .venv/bin/rerun {rrd}; in Foxglove: open the MCAP itself)")
    return 0 if reply.ok and reply.remaining_detected == 0 else 1
