"""``binpick paper [--json] [--method paper|improved|both] [--noise-mm S] [--seed S]``: the paper's experiment
(Hikizu, Mikami and Seki 2016, section 3) rerun through the whole stack, its figures printed beside ours.

The scene is ``sim.scene.paper_experiment_scene`` (the three cylinders at the published poses, settled). The
cell clears it as ``binpick demo`` does (its loop: measure, recognise, upper first then nearest, grasp, path,
pick), while this client keeps each scan (the taps of ``sim/scan``) and what the hardware reported of the
objects (``sim/reset`` and ``sim/execute`` replies). Then every scan is recognised again by each method asked
for, through the recognition service: the paper's (random starts; every start's fit returned for Fig. 14), the
paper's ICP from the improved seeds (``seeded``, with ``both``) and the improved one. ``services.cell.paper_eval``
turns the replies and the truth into the tables; the MCAP, its Rerun view and Figs. 14-17 as PNGs are written.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

from cli.stack import add_stack_arguments, bus_for, spec_from_args, status_table, wait_stack_alive
from common.errors import BinpickError
from common.messages.cell import CellEvent, RunReply, RunRequest
from common.messages.infra import RecorderStatus, StatusRequest
from common.messages.recognition import RecognizeReply, RecognizeRequest
from common.messages.sim import ExecuteReply, ResetReply, ScanReply
from common.supervisor import Supervisor
from sim.scene import CYLINDER, PAPER_NOISE_MM, paper_experiment_scene

__all__ = ["add_paper_parser", "cmd_paper"]

_METHODS = {"paper": ("paper",), "improved": ("improved",), "both": ("paper", "seeded", "improved")}
_MODES = {"paper": {"mode": "paper"}, "seeded": {"mode": "paper", "paper_seeding": "axis"},
          "improved": {"mode": "robust"}}


def add_paper_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="rerun the paper's experiment (section 3) and print its tables beside ours")
    add_stack_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object of the figures on stdout")
    p.add_argument("--method", choices=sorted(_METHODS), default="both",
                   help="recognition to evaluate: the paper's, the improved one, or both (and the paper's ICP "
                   "from the improved seeds); the cell picks with the improved one unless 'paper'")
    p.add_argument("--noise-mm", type=float, default=PAPER_NOISE_MM,
                   help=f"LRF range noise sigma [mm] (default {PAPER_NOISE_MM:.2f}: the paper's +-10 mm as 3 sigma)")
    p.add_argument("--seed", type=int, default=0, help="seeds the range noise and the recognition")
    p.add_argument("--lines-per-view", type=int, default=None,
                   help="scan lines per view sweep, the scan's density (default: the LRF's, 80)")
    p.add_argument("--recordings", default="recordings", help="directory for the MCAP, .rrd and pictures")
    p.add_argument("--timeout", type=float, default=90.0, help="wait for the services to come up [s]")
    p.add_argument("--session-timeout", type=float, default=600.0, help="bound on the cell's session [s]")
    p.add_argument("--no-view", action="store_true", help="skip the Rerun views and the pictures")
    p.add_argument("--no-png", action="store_true", help="skip the PNG pictures of Figs. 14-17 (headless viewer)")
    p.set_defaults(func=cmd_paper, session="paper")


class _Taps:
    """What the client keeps of the session: each scan, and the objects after each reset or execution."""

    def __init__(self, bus):
        self.lock = threading.Lock()
        self.scans: list[ScanReply] = []
        self.states: list[tuple[int, dict, str | None, float]] = []  # (stamp, name -> T, held, lifted [m])
        bus.subscribe("tap/sim/scan/reply", ScanReply, self._scan)
        bus.subscribe("tap/sim/reset/reply", ResetReply, lambda r: self._state(r, None, 0.0))
        bus.subscribe("tap/sim/execute/reply", ExecuteReply, lambda r: self._state(r, r.held, r.lifted_m))

    def _scan(self, r: ScanReply) -> None:
        with self.lock:
            self.scans.append(r)

    def _state(self, r, held: str | None, lifted_m: float) -> None:
        objs = {o.name: o.T_base_object.to_matrix() for o in r.objects}
        if r.ok and objs:
            with self.lock:
                self.states.append((r.stamp_ns, objs, held, lifted_m))

    def wait_scans(self, n: int, timeout_s: float = 10.0) -> list[ScanReply]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.scans) >= n:
                    break
            time.sleep(0.05)
        with self.lock:
            return sorted(self.scans, key=lambda s: s.stamp_ns)

    def truth_at(self, stamp_ns: int, gone: set[str]) -> dict:
        """The objects the hardware last reported before ``stamp_ns``, less those picked."""
        with self.lock:
            before = [s for s in sorted(self.states, key=lambda s: s[0]) if s[0] <= stamp_ns]
        if not before:
            raise BinpickError("no object poses from the hardware before the first scan (is sim/reset tapped?)")
        return {k: v for k, v in before[-1][1].items() if k not in gone}


def _recognize(bus, scan: ScanReply, method: str, first: bool, seed: int, crop) -> RecognizeReply:
    from services.cell.session import scans_of

    req = RecognizeRequest(scans=scans_of(scan), model_ids=[CYLINDER], crop_min_m=crop[0], crop_max_m=crop[1],
                           seed=seed, report_fits=first and method != "improved", **_MODES[method])
    rep = bus.call("recognition/recognize", req, RecognizeReply, timeout_s=120)
    if not rep.ok:
        raise BinpickError(f"the {method} recognition failed on a scan: {rep.reason}")
    return rep


def _session(args, scene, methods: tuple[str, ...], picking: str):
    """Run the stack: the cell's session, then every scan recognised again by each method."""
    from common.bus import Bus
    from services.cell.config import CellConfig
    from services.cell.paper_eval import Cycle
    from services.cell.session import workspace

    # the paper measures every view before every pick, and each scan is recognised again whole below
    cell = {"model_ids": [CYLINDER], "rescan": False}
    configs = {"cell": cell, "recognition": {"seed": args.seed, "mode": "paper" if picking == "paper" else "robust"}}
    crop = workspace(CellConfig(**cell), None)
    sup = Supervisor(args.run_dir)
    spec = spec_from_args(args, session=args.session)._replace(configs=configs)
    _say(f"[1/5] starting {', '.join(spec.services)} under supervisord (logs in {sup.run_dir / 'logs'})")
    sup.start(spec)
    try:
        with Bus(bus_for(args, "operator"), "paper") as bus:
            print(status_table(sup, wait_stack_alive(bus, sup, spec.services, args.timeout)), file=sys.stderr)
            status = bus.call("recorder/status", StatusRequest(), RecorderStatus, timeout_s=10)
            _say(f"[2/5] recording to {status.path}")
            taps = _Taps(bus)
            bus.subscribe("cell/event", CellEvent, _progress)
            _say(f"[3/5] the cell clears the paper's scene (noise sigma {args.noise_mm:.2f} mm, seed {args.seed}, "
                 f"picking with the {picking} recognition)")
            run = bus.call("cell/run", RunRequest(scene=scene, session=args.session), RunReply,
                           timeout_s=args.session_timeout)
            scans = taps.wait_scans(run.cycles)
            if not scans:
                raise BinpickError(f"the cell's session made no scan: {run.stop_reason or run.reason}")
            cycles = []
            for k, scan in enumerate(scans[:3]):
                gone = {p.held for p in run.picks if p.result == "picked" and p.cycle <= k and p.held}
                _say(f"[4/5] scan {k + 1}: recognising again with {', '.join(methods)}")
                replies = {m: _recognize(bus, scan, m, k == 0, args.seed, crop) for m in methods}
                cycles.append(Cycle(taps.truth_at(scan.stamp_ns, gone), replies))
    finally:
        _say("[5/5] stopping the services")
        sup.stop()
    return run, scans, cycles, taps, status.path


_T0 = time.monotonic()


def _say(text: str) -> None:
    """A progress line on stderr, with the time since the command started."""
    print(f"{time.monotonic() - _T0:6.1f} s  {text}", file=sys.stderr, flush=True)


def _progress(ev: CellEvent) -> None:
    if ev.kind == "pick_result" and ev.pick:
        _say(f"  cycle {ev.cycle}: {ev.pick.object_id}: {ev.pick.result} {ev.pick.reason}")
    elif ev.kind in ("target", "session_end"):
        _say(f"  cycle {ev.cycle}: {ev.kind}: {ev.message}")


def cmd_paper(args: argparse.Namespace) -> int:
    from cli.paper_views import write_views
    from services.cell.paper_eval import evaluate, jsonable
    from services.cell.paper_tables import render_paper

    t0 = time.perf_counter()
    scene = paper_experiment_scene(args.noise_mm, args.seed, args.lines_per_view)  # bad values: one line, no stack
    methods = _METHODS[args.method]
    picking = "paper" if args.method == "paper" else "improved"
    run, scans, cycles, taps, mcap = _session(args, scene, methods, picking)
    figures = evaluate(cycles, run, list(methods), args.noise_mm, args.seed, len(scans[0].points), picking)
    figures["setup"]["lines_per_view"] = scene.lrf.lines_per_view
    figures["recording"] = str(mcap)
    if not args.no_view:
        figures["views"] = write_views(Path(mcap), scans[0], cycles[0], run, taps.states, methods,
                                       png=not args.no_png, say=_say)
    figures["wall_s"] = time.perf_counter() - t0
    out = jsonable(figures)
    if args.json:
        print(json.dumps(out))
    else:
        print(render_paper(out))
        print(f"\nrecording: {mcap}")
        for k, v in out.get("views", {}).items():
            print(f"{k}: " + ("\n  ".join(["", *v]) if isinstance(v, list) else v))
        print(f"wall time: {out['wall_s']:.0f} s")
    return 0 if run.picked == run.objects_in_scene and run.objects_in_scene else 1
