"""``binpick bench fleet --cells N --workers M --objects K --seed S``: N cells on one bus clear N piles at once
with M shared workers of each kind, against one cell alone clearing the same N piles one after another, both
stacks up side by side (every service a real process under supervisord) and run in turns (``--rounds``,
alternating which goes first); reports picks per hour per cell and for the fleet beside one cell's, and how the
planners' requests spread over the workers."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np

from common.bus_config import BusConfig, free_loopback_port
from common.messages.cell import RunReply, RunRequest
from common.messages.infra import WorkerLoad
from common.parts.arguments import add_catalogue_arguments, catalogue_from_args
from common.supervisor import StackSpec, Supervisor, stack_programs

__all__ = ["add_arguments", "render", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cells", type=int, default=2, help="cells of the fleet (2..16)")
    p.add_argument("--workers", type=int, default=2, help="workers of each planner kind the cells share (1..16)")
    p.add_argument("--objects", type=int, default=5, help="objects per pile")
    p.add_argument("--seed", type=int, default=0, help="cell k (and the lone cell's k-th pile) uses seed S + k")
    p.add_argument("--rounds", type=int, default=1, help="turns of (one cell, the fleet), medians reported")
    p.add_argument("--session-timeout", type=float, default=900.0, help="per pile [s]")
    add_catalogue_arguments(p)



class _Stack:
    """One stack under supervisord in a temp dir, with an operator's bus and the workers' last load samples."""

    def __init__(self, tmp: Path, name: str, cells: int, workers: int, catalogue, models):
        self.spec = StackSpec(run_dir=tmp / name / "run", port=free_loopback_port(),
                              namespace=name + uuid.uuid4().hex[:6],
                              session=name, recordings=tmp / name / "recordings", catalogue=catalogue,
                              models=models, cells=cells, workers=workers)
        self.sup = Supervisor(self.spec.run_dir)
        self.bus = None
        self.loads: dict[tuple[str, str], WorkerLoad] = {}

    def start(self) -> None:
        from common.bus import Bus

        self.sup.start(self.spec)
        self.bus = Bus(BusConfig.client(self.spec.router, namespace=self.spec.namespace,
                                        security_dir=self.spec.security_dir, identity="operator"), "bench")
        self.bus.subscribe("*/*/load", WorkerLoad, lambda m: self.loads.__setitem__((m.service, m.worker), m))
        self.bus.wait_alive([p.alive for p in stack_programs(self.spec)], timeout_s=180)

    def cpu_s(self) -> float:
        """CPU time [s] used so far by every process of the stack (user + system, /proc/<pid>/stat)."""
        tick = os.sysconf("SC_CLK_TCK")
        total = 0.0
        for p in self.sup.processes():
            try:
                fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                pass
        return total

    def stop(self) -> None:
        if self.bus is not None:
            self.bus.close()
        self.sup.stop()

    def clear(self, cell: str, pile: int, objects: int, models, timeout_s: float) -> tuple[RunReply, float]:
        from sim.scene import random_pile_scene

        key = f"{cell}/cell/run" if cell else "cell/run"
        t0 = time.perf_counter()
        r = self.bus.call(key, RunRequest(scene=random_pile_scene(objects, pile, models=models),
                                          session=f"{cell or 'cell'}_pile{pile}", model_ids=models), RunReply,
                          timeout_s=timeout_s)
        return r, time.perf_counter() - t0


def _alone(stack: _Stack, args, models) -> dict:
    """One cell clears the N piles one after another."""
    picked, wall, cpu0 = 0, 0.0, stack.cpu_s()
    for k in range(args.cells):
        r, dt = stack.clear("", args.seed + k, args.objects, models, args.session_timeout)
        picked, wall = picked + r.picked, wall + dt
        print(f"    one cell, pile {k + 1}/{args.cells}: picked {r.picked}/{r.objects_in_scene} in {dt:.0f} s",
              file=sys.stderr, flush=True)
    cpu = stack.cpu_s() - cpu0
    return {"picked": picked, "objects": args.cells * args.objects, "wall_s": wall,
            "picks_per_hour": 3600 * picked / wall if wall else 0.0, "cpu_s_per_pick": cpu / max(picked, 1)}


def _fleet(stack: _Stack, args, models) -> dict:
    """The N cells clear their piles at once."""
    out: dict[str, tuple[RunReply, float]] = {}
    errors: list[str] = []

    def one(k: int) -> None:
        try:
            out[f"cell{k}"] = stack.clear(f"cell{k}", args.seed + k, args.objects, models, args.session_timeout)
        except Exception as exc:  # reported below, never lost in the thread
            errors.append(f"cell{k}: {exc}")

    before = {k: (v.served, v.busy_s) for k, v in stack.loads.items()}
    cpu0 = stack.cpu_s()
    t0 = time.perf_counter()
    threads = [threading.Thread(target=one, args=(k,)) for k in range(args.cells)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    cpu = stack.cpu_s() - cpu0
    if errors:
        raise RuntimeError("; ".join(errors))
    per_cell = {c: {"picked": r.picked, "objects": r.objects_in_scene, "wall_s": dt,
                    "picks_per_hour": 3600 * r.picked / dt if dt else 0.0} for c, (r, dt) in sorted(out.items())}
    for c, f in per_cell.items():
        print(f"    fleet, {c}: picked {f['picked']}/{f['objects']} in {f['wall_s']:.0f} s", file=sys.stderr,
              flush=True)
    served = {f"{s}/{w}": {"requests": m.served - before.get((s, w), (0, 0.0))[0],
                           "busy_share": (m.busy_s - before.get((s, w), (0, 0.0))[1]) / wall}
              for (s, w), m in sorted(stack.loads.items())}
    picked = sum(f["picked"] for f in per_cell.values())
    return {"picked": picked, "objects": sum(f["objects"] for f in per_cell.values()), "wall_s": wall,
            "picks_per_hour": 3600 * picked / wall if wall else 0.0, "cpu_s_per_pick": cpu / max(picked, 1),
            "cells": per_cell, "workers": served}


def _median(rounds: list[dict], *path: str) -> float:
    vals = []
    for r in rounds:
        for p in path:
            r = r[p]
        vals.append(r)
    return float(np.median(vals))


def run(args: argparse.Namespace) -> dict:
    from common.errors import ConfigError

    if not 2 <= args.cells <= 16 or not 1 <= args.workers <= 16 or args.rounds < 1:
        raise ConfigError(f"--cells must be 2..16 (got {args.cells}), --workers 1..16 (got {args.workers}), "
                          f"--rounds at least 1 (got {args.rounds})")
    _, catalogue, models = catalogue_from_args(args)
    tmp = Path(tempfile.mkdtemp(prefix="binpick-fleet-"))
    alone = _Stack(tmp, "alone", 1, 1, catalogue, models)
    fleet = _Stack(tmp, "fleet", args.cells, args.workers, catalogue, models)
    rounds_alone, rounds_fleet = [], []
    try:
        for s in (alone, fleet):
            s.start()
        for i in range(args.rounds):
            order = [("one cell", alone), ("fleet", fleet)][:: 1 if i % 2 == 0 else -1]
            for label, s in order:
                print(f"  round {i + 1}/{args.rounds}: {label}", file=sys.stderr, flush=True)
                (rounds_alone if s is alone else rounds_fleet).append(
                    _alone(s, args, models) if s is alone else _fleet(s, args, models))
    finally:
        for s in (fleet, alone):
            s.stop()
    cells = sorted(rounds_fleet[0]["cells"])
    single = _median(rounds_alone, "picks_per_hour")
    total = _median(rounds_fleet, "picks_per_hour")
    return {
        "cells": args.cells, "workers": args.workers, "objects_per_pile": args.objects, "seed": args.seed,
        "rounds": args.rounds, "cores": os.cpu_count(),
        "one_cell": {"picks_per_hour": single, "wall_s": _median(rounds_alone, "wall_s"),
                     "cpu_s_per_pick": _median(rounds_alone, "cpu_s_per_pick"),
                                            "picked": rounds_alone[-1]["picked"],
                                            "objects": rounds_alone[-1]["objects"]},
        "fleet": {"picks_per_hour": total, "wall_s": _median(rounds_fleet, "wall_s"),
                  "cpu_s_per_pick": _median(rounds_fleet, "cpu_s_per_pick"),
                  "picked": rounds_fleet[-1]["picked"], "objects": rounds_fleet[-1]["objects"],
                  "speedup": total / single if single else 0.0},
        "per_cell": {c: {"picks_per_hour": _median(rounds_fleet, "cells", c, "picks_per_hour"),
                         "picked": rounds_fleet[-1]["cells"][c]["picked"]} for c in cells},
        "workers_last_round": rounds_fleet[-1]["workers"],
        "rounds_detail": {"one_cell": rounds_alone, "fleet": rounds_fleet},
    }


def render(f: dict) -> str:
    one, fl = f["one_cell"], f["fleet"]
    seeds = f"{f['seed']}..{f['seed'] + f['cells'] - 1}"
    rows = [f"fleet: {f['cells']} cells x {f['objects_per_pile']} objects (seeds {seeds}), {f['workers']} workers "
            f"of each kind shared; medians of {f['rounds']} round(s), each stack in turn",
            f"  {'':<12} {'picks/h':>8} {'picked':>8} {'wall [s]':>9} {'cpu/pick [s]':>13}",
            f"  {'one cell':<12} {one['picks_per_hour']:>8.0f} {one['picked']:>4}/{one['objects']:<3} "
            f"{one['wall_s']:>9.1f} {one['cpu_s_per_pick']:>13.1f}   (the same piles one after another)"]
    for c, v in f["per_cell"].items():
        rows.append(f"  {c:<12} {v['picks_per_hour']:>8.0f} {v['picked']:>8}")
    rows.append(f"  {'fleet':<12} {fl['picks_per_hour']:>8.0f} {fl['picked']:>4}/{fl['objects']:<3} "
                f"{fl['wall_s']:>9.1f} {fl['cpu_s_per_pick']:>13.1f}   x{fl['speedup']:.2f} one cell's picks per hour "
                f"({f['cores']} cores: the sim runs faster than real time, so every stage is CPU)")
    rows.append("  workers (last round): " + ", ".join(
        f"{w} {v['requests']} req ({v['busy_share']:.0%} busy)" for w, v in f["workers_last_round"].items()))
    return "\n".join(rows)
