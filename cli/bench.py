"""``binpick bench <stage> [--json]``: every benchmark is a module with ``add_arguments``, ``run``, ``render``."""

from __future__ import annotations

import argparse
import importlib
import json
import sys

__all__ = ["STAGES", "add_bench_parsers", "cmd_bench"]

STAGES: dict[str, str] = {
    "bus": "common.bench_bus",
    "geometry": "common.bench_geometry",
    "sim": "sim.bench",
    "recognition": "services.recognition.bench",
    "planning": "services.path.bench",
    "clearing": "services.cell.bench",
    "fleet": "services.cell.fleet_bench",
}


def add_bench_parsers(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks: speed and quality figures")
    stages = bench.add_subparsers(dest="stage", required=True)
    for stage, module in STAGES.items():
        p = stages.add_parser(stage, help=f"benchmark {stage}")
        p.add_argument("--json", action="store_true", help="print one JSON object of figures on stdout")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name and module.startswith(exc.name):
                p.set_defaults(bench_missing=f"{module} is not built yet")
                continue
            raise
        mod.add_arguments(p)
        p.set_defaults(bench_module=mod)


def cmd_bench(args: argparse.Namespace) -> int:
    if getattr(args, "bench_missing", None):
        print(f"binpick bench {args.stage}: {args.bench_missing}", file=sys.stderr)
        return 2
    figures = args.bench_module.run(args)
    if args.json:
        print(json.dumps(figures))
    else:
        print(args.bench_module.render(figures))
    return 0
