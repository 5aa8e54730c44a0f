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

from cli.stack import (
    add_catalogue_arguments,
    add_stack_arguments,
    bus_for,
    catalogue_from_args,
    spec_from_args,
    status_table,
    wait_stack_alive,
)
from common.errors import ConfigError
from common.messages.cell import CellEvent, RunReply, RunRequest
from common.messages.infra import RecorderStatus, StatusRequest
from common.supervisor import Supervisor

__all__ = ["add_demo_parser", "cmd_demo"]


def _common(p: argparse.ArgumentParser) -> None:
    add_stack_arguments(p)
    add_catalogue_arguments(p)
    p.add_argument("--recordings", default="recordings", help="directory for the MCAP and .rrd")
    p.add_argument("--timeout", type=float, default=90.0, help="wait for the services to come up [s]")
    p.add_argument("--session-timeout", type=float, default=1800.0, help="bound on the whole session [s]")
    p.add_argument("--max-cycles", type=int, default=None, help="bound on scan-recognise cycles")
    p.add_argument("--no-view", action="store_true", help="skip the .rrd conversion")
    p.add_argument("--json", action="store_true", help="print one JSON object (the session's reply, the "
                   "recording, the .rrd) on stdout instead of the table")


def add_demo_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: clear the paper's scene (three cylinders, one across two), "
                       "or a pile of one part (--part)")
    _common(p)
    p.add_argument("--part", default=None, metavar="NAME",
                   help="clear a pile of this part instead (a part of the catalogue; an example part - hex_bolt, "
                   "l_angle, t_pipe, bracket - is added to the catalogue first when it is not there)")
    p.add_argument("--objects", type=int, default=4, help="--part: parts in the pile")
    p.add_argument("--seed", type=int, default=0, help="--part: the pile's seed")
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


def _part_pile(args: argparse.Namespace):
    """The pile of ``--part`` (the example part added to the catalogue first if it is missing); the
    catalogue directory is made explicit in ``args`` so every service reads the same one."""
    from cli.part import add_part
    from common.parts import default_catalogue_dir, load_catalogue
    from common.parts.examples import EXAMPLES, write_example_stl
    from sim.scene import random_pile_scene

    root = Path(args.catalogue).expanduser().resolve() if args.catalogue else default_catalogue_dir()
    if args.part not in load_catalogue(root if root.exists() else None):
        if args.part not in EXAMPLES:
            raise ConfigError(f"no part '{args.part}' in the catalogue {root}; add it with `binpick part add FILE "
                              f"--name {args.part}`, or use an example part: {', '.join(EXAMPLES)}")
        print(f"[0/4] adding the example part '{args.part}' to {root}", file=sys.stderr, flush=True)
        add_part(write_example_stl(args.part, root / "_sources" / f"{args.part}.stl"), args.part, root)
    args.catalogue, args.models = str(root), args.part
    args.session = f"demo_{args.part}"
    return random_pile_scene(args.objects, args.seed, models=(args.part,))


def cmd_demo(args: argparse.Namespace) -> int:
    from common.bus import Bus
    from services.cell.table import render_session
    from sim.scene import check_models, load_scene, scene_models

    scene = load_scene(args.scene) if args.scene else None
    if getattr(args, "part", None):
        scene = _part_pile(args)
    catalogue, _, models = catalogue_from_args(args)
    if scene is not None:
        bad = check_models(scene, catalogue)
        if bad:
            raise ConfigError(f"scene '{args.scene}': {bad}")
    # the parts in the bin: --models, else the ones the scene holds (the cell looks for those)
    model_ids = models or (scene_models(scene) if scene is not None else None)
    sup = Supervisor(args.run_dir)
    spec = spec_from_args(args, session=args.session)
    if args.record:
        spec = spec._replace(configs={"recorder": {"path": str(Path(args.record).resolve())}})
    print(f"[1/4] starting {', '.join(spec.services)} under supervisord (logs in {sup.run_dir / 'logs'})",
          file=sys.stderr, flush=True)
    sup.start(spec)
    reply: RunReply | None = None
    try:
        with Bus(bus_for(args, "operator"), "demo") as bus:
            alive = wait_stack_alive(bus, sup, spec.services, args.timeout)
            print(status_table(sup, alive), file=sys.stderr)
            status = bus.call("recorder/status", StatusRequest(), RecorderStatus, timeout_s=10)
            print(f"[2/4] recording to {status.path}", file=sys.stderr, flush=True)
            print(f"[3/4] clearing scene '{scene.name if scene else 'paper'}'", file=sys.stderr, flush=True)
            bus.subscribe("cell/event", CellEvent, _progress)
            reply = bus.call("cell/run", RunRequest(scene=scene, session=args.session, max_cycles=args.max_cycles,
                                                    model_ids=model_ids), RunReply, timeout_s=args.session_timeout)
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
