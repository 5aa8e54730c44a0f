"""binpick view FILE [-o out.rrd] [--png DIR]: a recording as a Rerun recording, and PNG snapshots.
binpick view --live [--connect URL] / --foxglove [--ws-port P]: a running stack, live, in Rerun or Foxglove."""

from __future__ import annotations

import argparse
import ipaddress
import json
import sys
import time
from pathlib import Path
from urllib.parse import urlparse

from cli.stack import add_stack_arguments, bus_for
from common.errors import ConfigError

__all__ = ["add_view_parser", "check_loopback_url", "cmd_view"]


def add_view_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="a recording as a Rerun .rrd (and PNG snapshots), or a running stack live in "
                       "Rerun (--live) or Foxglove (--foxglove)",
                       description="Convert a recording to a Rerun .rrd, or stream a running stack (binpick up, "
                       "binpick demo) live: to a Rerun viewer with the same drawings as the .rrd (--live), and/or "
                       "over the Foxglove WebSocket protocol on 127.0.0.1 with the channels a recording holds "
                       "(--foxglove). The live views run until Ctrl-C.")
    p.add_argument("file", nargs="?", help="the MCAP recording to convert (not with --live or --foxglove)")
    p.add_argument("-o", "--output", help="the .rrd to write (default: beside the MCAP)")
    p.add_argument("--png", metavar="DIR", help="also save PNG snapshots through a headless Rerun viewer")
    p.add_argument("--recover", action="store_true", help="read an unfinished (crashed) recording")
    p.add_argument("--json", action="store_true", help="print one JSON object (the .rrd, what was drawn) on stdout")
    live = p.add_argument_group("live views of a running stack")
    live.add_argument("--live", action="store_true", help="stream the stack to a Rerun viewer")
    live.add_argument("--connect", metavar="URL", help="with --live: the Rerun viewer or server to stream to, on "
                      "this machine (e.g. rerun+http://127.0.0.1:9876/proxy); default: spawn a viewer")
    live.add_argument("--foxglove", action="store_true", help="serve the stack over the Foxglove WebSocket "
                      "protocol on 127.0.0.1 (open ws://127.0.0.1:PORT in Foxglove)")
    live.add_argument("--ws-port", type=int, default=8765, help="with --foxglove: the WebSocket port (0: any free "
                      "one; default 8765)")
    live.add_argument("--wait-s", type=float, default=120.0, help="how long to wait for the stack's credentials "
                      "when started before it [s] (default 120)")
    p.add_argument("--cell", default="", help="one cell of a fleet (cell0, cell1, ...), in a recording or live: "
                   "its own keys and the shared workers' requests it made")
    add_stack_arguments(p)
    p.set_defaults(func=cmd_view)


def check_loopback_url(url: str) -> str:
    """``url`` if its host is on this machine (127.0.0.0/8, ::1, localhost), else a ConfigError naming it."""
    host = urlparse(url).hostname or ""
    try:
        ok = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise ConfigError(f"--connect {url}: the host '{host}' is not on this machine; live views stay on loopback "
                          "(e.g. rerun+http://127.0.0.1:9876/proxy)")
    return url


def cmd_view(args: argparse.Namespace) -> int:
    if args.live or args.foxglove:
        if args.file:
            raise ConfigError(f"give a recording ({args.file}) or --live / --foxglove, not both")
        return _live(args)
    if not args.file:
        raise ConfigError("give a recording FILE to convert, or --live / --foxglove for a running stack")
    if args.connect:
        raise ConfigError("--connect goes with --live")
    from cli.files import check_recording
    from common.view import convert, snapshot

    check_recording(args.file)
    st = convert(args.file, args.output, recover=True if args.recover else None,
                 progress=None if args.json else lambda n: print(f"  {n} messages", file=sys.stderr, flush=True),
                 cell=args.cell)
    if args.cell and st.messages == 0:
        raise ConfigError(f"no messages of cell '{args.cell}' in {args.file} (a fleet's cells are cell0, cell1, "
                          "...; a single cell's recording needs no --cell)")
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


def _wait_for_stack(args: argparse.Namespace, stop) -> None:
    """A live view may start before the stack it watches (``binpick demo`` in another terminal): wait, up to
    ``--wait-s``, for the stack's credentials in its run directory (the first ``binpick up`` writes them)."""
    from common.security.credentials import Credentials

    cred = Credentials(Path(args.run_dir) / "security")
    deadline = time.monotonic() + args.wait_s
    if not cred.identity_file("readonly").exists():
        print(f"live: waiting up to {args.wait_s:.0f} s for a stack in {Path(args.run_dir).resolve()} (binpick up "
              "or binpick demo with the same --run-dir)", file=sys.stderr, flush=True)
    while not cred.identity_file("readonly").exists() and time.monotonic() < deadline and not stop.is_set():
        stop.wait(0.2)
    cred.identity("readonly")  # there now, or the one-line error naming the directory


def _live(args: argparse.Namespace) -> int:
    from common.bus import Bus
    from common.fleet_keys import in_cell
    from common.live import LiveFeed
    from common.service_main import stop_event

    stop = stop_event()  # Ctrl-C or SIGTERM ends the stream cleanly (the Rerun stream flushed)
    sinks, closers = [], []
    try:
        if args.foxglove:
            from common.foxglove.server import FoxgloveLive

            fox = FoxgloveLive(args.ws_port)
            sinks.append(fox.feed)
            closers.append(fox.stop)
            print(f"foxglove: serving on ws://127.0.0.1:{fox.port} (in Foxglove: Open connection, Foxglove "
                  "WebSocket; layout docs/foxglove/layout.json)", file=sys.stderr, flush=True)
        if args.live:
            import rerun as rr

            from common.view import RerunMapper
            from common.view.blueprint import blueprint

            rec = rr.RecordingStream("binpick", recording_id=f"live-{time.strftime('%Y%m%dT%H%M%S')}")
            if args.connect:
                rec.connect_grpc(check_loopback_url(args.connect), default_blueprint=blueprint())
            else:
                rec.spawn(default_blueprint=blueprint())
            view = RerunMapper(rec)
            sinks.append(view.draw)
            closers.append(lambda: (rec.flush(), rec.disconnect()))
            print(f"rerun: streaming to {args.connect or 'a new viewer'}", file=sys.stderr, flush=True)

        def sink(topic: str, schema_name: str, payload: bytes, log_time_ns: int) -> None:
            if args.cell and not in_cell(args.cell, topic, payload):  # one cell of a fleet
                return
            for s in sinks:
                s(topic, schema_name, payload, log_time_ns)

        _wait_for_stack(args, stop)
        with Bus(bus_for(args), "view") as bus:
            feed = LiveFeed(bus, sink)
            print(f"live: following the stack on tcp/127.0.0.1:{args.port} (namespace '{args.namespace}'); "
                  "Ctrl-C to stop", file=sys.stderr, flush=True)
            stop.wait()
            st = feed.close()
    finally:
        for close in reversed(closers):
            close()
    print(f"streamed {st.delivered} of {st.received} messages ({st.dropped} dropped, {st.failed} failed)")
    return 0
