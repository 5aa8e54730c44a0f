"""``binpick bench clearing --piles N --objects M --seed S``: clear random piles of mixed cylinders and square
pillars with the whole stack (every service a real process under supervisord) and report pick success per
attempt, the share of objects cleared, contacts with non-targets, retries, the cycle time per pick (robot time
by phase, the scans' sweeps included, plus the compute the arm waited for) and picks per hour, compute time per
pick by phase (and with the grasp and path searches on the targets its cycle tried first) and each service's
peak memory."""

from __future__ import annotations

import argparse
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

from common.bus_config import BusConfig, free_loopback_port
from common.messages.cell import RunReply, RunRequest
from common.parts.arguments import add_catalogue_arguments, catalogue_from_args
from common.progress import note, progress
from common.supervisor import SERVICES, StackSpec, Supervisor
from services.cell.cycle import cycle_figures

__all__ = ["add_arguments", "peak_rss_mb", "render", "run", "tracking_figures"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--piles", type=int, default=20)
    p.add_argument("--objects", type=int, default=10)
    p.add_argument("--seed", type=int, default=0, help="pile i uses seed S + i")
    p.add_argument("--container", default="bin", help="the bin: 'bin' (0.40 m square, 0.10 m walls) or 'euro' "
                   "(a 600 x 400 x 220 mm Euro box), each with its drop-off box beside it")
    p.add_argument("--cell-config", default=None, metavar="JSON", help="cell config fields to override, a JSON "
                   "object (e.g. '{\"rescan\": false}': every view scanned every cycle)")
    p.add_argument("--recordings", default=None, help="keep the session MCAP here (default: a temp dir)")
    p.add_argument("--session-timeout", type=float, default=900.0, help="per pile [s]")
    add_catalogue_arguments(p)



def peak_rss_mb(pid: int) -> float:
    """Peak resident memory of a process [MiB] (VmHWM)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def _cell_config(text: str | None) -> dict:
    """The ``--cell-config`` overrides, checked against the cell's config (a one-line error naming the field)."""
    import json

    from pydantic import ValidationError

    from common.errors import ConfigError
    from services.cell.config import CellConfig

    if not text:
        return {}
    try:
        over = json.loads(text)
        CellConfig(**over)
    except (ValueError, TypeError, ValidationError) as exc:
        msg = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()) if isinstance(
            exc, ValidationError) else str(exc)
        raise ConfigError(f"--cell-config {text!r} is not a valid cell config: {msg}") from None
    return over


def tracking_figures(rec_dir: Path) -> dict:
    """The sim's servo tracking over every executed motion the recordings in ``rec_dir`` hold: the largest
    tracking error and the median of each motion's largest [rad] (its protective stop is 0.15 rad)."""
    import json

    from common.replay import recorded_calls

    worst = []
    for path in sorted(Path(rec_dir).glob("*.mcap")):
        for c in recorded_calls(path, "sim", ("execute",)):
            if c.reply is not None and not c.error:
                worst.append(float(json.loads(c.reply.data).get("tracking_error_max_rad", 0.0)))
    return {"tracking_error_max_rad": max(worst) if worst else float("nan"),
            "tracking_error_median_rad": float(np.median(worst)) if worst else float("nan"), "motions": len(worst)}


def _pct(a: list[float], q: float) -> float:
    return float(np.percentile(a, q)) if a else float("nan")


def run(args: argparse.Namespace) -> dict:
    from common.bus import Bus
    from sim.scene import random_pile_scene

    _, catalogue, models = catalogue_from_args(args)
    random_pile_scene(args.objects, args.seed, models=models, container=args.container)  # bad flags: before start
    cell_cfg = _cell_config(args.cell_config)
    tmp = Path(tempfile.mkdtemp(prefix="binpick-clearing-"))
    rec_dir = Path(args.recordings) if args.recordings else tmp / "recordings"
    spec = StackSpec(run_dir=tmp / "run", port=free_loopback_port(), namespace="clear" + uuid.uuid4().hex[:6],
                     services=tuple(SERVICES), session="clearing", recordings=rec_dir, catalogue=catalogue,
                     models=models, configs={"cell": cell_cfg} if cell_cfg else None)
    sup = Supervisor(spec.run_dir)
    sup.start(spec)
    replies: list[RunReply] = []
    wall: list[float] = []
    try:
        with Bus(BusConfig.client(spec.router, namespace=spec.namespace, security_dir=spec.security_dir,
                                  identity="operator"), "bench") as bus:
            bus.wait_alive(list(spec.services), timeout_s=120)
            for i in progress(range(args.piles), "clearing piles", unit="pile"):
                scene = random_pile_scene(args.objects, args.seed + i, models=models, container=args.container)
                t0 = time.perf_counter()
                r = bus.call("cell/run", RunRequest(scene=scene, session=f"pile{i}", model_ids=models), RunReply,
                             timeout_s=args.session_timeout)
                wall.append(time.perf_counter() - t0)
                replies.append(r)
                note(f"  pile {i + 1}/{args.piles} ({scene.name}): picked {r.picked}/{r.objects_in_scene} in "
                     f"{r.attempts} attempts ({r.unplanned} targets unplanned), {wall[-1]:.0f} s; {r.stop_reason}")
        memory = {p.name: round(peak_rss_mb(p.pid), 1) for p in sup.processes() if p.pid}
    finally:
        sup.stop()
    picks = [p for r in replies for p in r.picks]
    executed = [p for p in picks if p.result not in ("no_grasp", "no_path", "error", "nudged")]
    nudged = [p for p in picks if p.result == "nudged"]
    ok = [p for p in picks if p.result == "picked"]
    total = sum(r.objects_in_scene for r in replies)
    phase = {k: [getattr(p.times, k) for p in ok] for k in ("scan_s", "recognize_s", "grasp_s", "path_s",
                                                               "pick_s", "place_s")}
    compute = [p.times.compute_s for p in ok]
    # the same, plus the grasp and path searches on the targets tried before it in its cycle (no grasp / path)
    cycle = [p.times.recognize_s + sum(q.times.grasp_s + q.times.path_s for q in r.picks
                                                        if q.cycle == p.cycle)
             for r in replies for p in r.picks if p.result == "picked"]
    reasons: dict[str, int] = {}
    for p in picks:
        if p.result not in ("picked", "nudged"):
            reasons[p.result] = reasons.get(p.result, 0) + 1
    return {
        "piles": args.piles, "objects_per_pile": args.objects, "seed": args.seed, "container": args.container,
        "cell_config": cell_cfg,
        "catalogue": str(catalogue) if catalogue else "built-in", "models": list(models) if models else "default",
        "objects": total, "picked": len(ok), "attempts": len(executed),
        "unplanned_targets": len(picks) - len(executed) - len(nudged),
        "nudges": len(nudged),
        "pick_success_per_attempt": len(ok) / len(executed) if executed else 0.0,
        "cleared_share": len(ok) / total if total else 0.0,
        "piles_cleared": sum(r.remaining_detected == 0 and r.picked == r.objects_in_scene for r in replies),
        "contacts_non_target": sum(r.contacts_non_target for r in replies),
        "retries": len(executed) - len(ok), "failures_by_result": reasons,
        "compute_per_pick_s": {"median": _pct(compute, 50), "p90": _pct(compute, 90)},
        "compute_per_pick_cycle_s": {"median": _pct(cycle, 50), "p90": _pct(cycle, 90)},
        "phase_median_s": {k[:-2]: _pct(v, 50) for k, v in phase.items()},
        **cycle_figures([r.cycle_times for r in replies]),
        "pile_wall_s": {"median": _pct(wall, 50), "max": max(wall) if wall else 0.0},
        "peak_rss_mb": memory,
        "servo_tracking": tracking_figures(rec_dir),
        "stop_reasons": [r.stop_reason for r in replies],
        "recordings": str(rec_dir),
    }


def render(f: dict) -> str:
    ph = f["phase_median_s"]
    return "\n".join([
        f"clearing: {f['piles']} piles x {f['objects_per_pile']} objects (seed {f['seed']}), parts "
        f"{f.get('models', 'default')} from {f.get('catalogue', 'built-in')}",
        f"  pick success per attempt  {f['pick_success_per_attempt']:.1%}  ({f['picked']}/{f['attempts']} "
        f"executed; {f['unplanned_targets']} targets had no grasp or path)   goal >= 95 %",
        f"  objects cleared           {f['cleared_share']:.1%}  ({f['picked']}/{f['objects']}), piles cleared "
        f"{f['piles_cleared']}/{f['piles']}   goal >= 98 %",
        f"  contacts with non-targets {f['contacts_non_target']}   goal 0",
        f"  nudges (wall, neighbour)  {f.get('nudges', 0)}",
        f"  retries                   {f['retries']}  {f['failures_by_result']}",
        f"  cycle per pick            median {f['cycle_s']['median']:.2f} s, p90 {f['cycle_s']['p90']:.2f} s "
        f"(robot time and the compute waited for), {f['picks_per_hour']:.0f} picks/h   goal <= 6 s median",
        "  ... by phase (medians) [s] " + ", ".join(f"{k} {v:.2f}" for k, v in f["cycle_phase_median_s"].items()),
        f"  compute per pick          median {f['compute_per_pick_s']['median']:.2f} s, p90 "
        f"{f['compute_per_pick_s']['p90']:.2f} s (recognize + grasp + path; waited for: median "
        f"{f['compute_wait_per_pick_s']['median']:.2f} s)   goal <= 0.3 s median",
        f"  ... with its cycle's      median {f['compute_per_pick_cycle_s']['median']:.2f} s, p90 "
        f"{f['compute_per_pick_cycle_s']['p90']:.2f} s   (plus the searches on targets tried first)",
        "  wall time medians [s]     " + ", ".join(f"{k} {v:.3f}" for k, v in ph.items()),
        f"  pile wall time            median {f['pile_wall_s']['median']:.0f} s, max {f['pile_wall_s']['max']:.0f} s",
        "  peak memory [MiB]         " + ", ".join(f"{k} {v:.0f}" for k, v in f["peak_rss_mb"].items()),
        f"  servo tracking            max {f['servo_tracking']['tracking_error_max_rad']:.4f} rad, median of the "
        f"motions' max {f['servo_tracking']['tracking_error_median_rad']:.4f} rad over "
        f"{f['servo_tracking']['motions']} motions (protective stop 0.15 rad)",
    ])
