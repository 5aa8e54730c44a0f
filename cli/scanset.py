"""``binpick scanset --kind {paper,clutter} --seeds A:B --sigma-mm S -o DIR``: write simulated scan sets in the
shared recognition-bench format (``sim.scanset``), one ``.npz`` per seed, for ``binpick bench recognition``."""

from __future__ import annotations

import argparse
import json

__all__ = ["add_scanset_parser"]


def add_scanset_parser(sub: argparse._SubParsersAction) -> None:
    from sim.scanset import KINDS, WALLS

    p = sub.add_parser("scanset", help="write seeded simulated scan sets (.npz, the shared recognition-bench "
                       "format) for binpick bench recognition DIR")
    p.add_argument("--kind", choices=KINDS, required=True, help="paper: three cylinders; clutter: + two "
                   "pillars, bin walls, 3 %% outliers")
    p.add_argument("--seeds", required=True, help="A:B = seeds A .. B-1 (a Python range), or one seed A")
    p.add_argument("--sigma-mm", type=float, required=True, help="gaussian range noise std [mm]")
    p.add_argument("--walls", choices=WALLS, default="keep",
                   help="clutter: keep the bin walls' points (default) or drop them")
    p.add_argument("-o", "--output", required=True, help="directory to write the files into")
    p.add_argument("--json", action="store_true", help="print one JSON object (the files written) on stdout")
    p.set_defaults(func=cmd_scanset)


def cmd_scanset(args: argparse.Namespace) -> int:
    from common.errors import ConfigError
    from common.progress import progress
    from sim.scanset import parse_seeds, write_scansets

    if args.sigma_mm < 0:
        raise ConfigError(f"--sigma-mm must be >= 0, got {args.sigma_mm}")
    seeds = parse_seeds(args.seeds)
    written = write_scansets(args.kind, progress(seeds, "scan sets", total=len(seeds), unit="set"),
                             args.sigma_mm / 1000.0, args.output, walls=args.walls)
    if args.json:
        print(json.dumps({"files": [{"path": str(path), "points": len(s.points), "outliers": s.n_outliers,
                                     "objects": len(s.truth_T), "settled": s.settled,
                                     "settle_drift_m": s.settle_drift_m} for path, s in written]}))
        return 0
    for path, s in written:
        print(f"wrote {path}: {len(s.points)} points ({s.n_outliers} outliers), {len(s.truth_T)} objects, "
              f"settled={s.settled} (moved <= {s.settle_drift_m * 1000:.1f} mm)")
    return 0
