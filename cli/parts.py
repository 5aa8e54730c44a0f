"""binpick parts [--catalogue FILE] [--json]: the part models the cell knows, with their sizes."""

from __future__ import annotations

import argparse
import json

__all__ = ["add_parts_parser", "cmd_parts"]


def add_parts_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("parts", help="list the part models of the catalogue (shape, sizes, symmetry)")
    p.add_argument("--catalogue", metavar="FILE", help="a catalogue JSON file (default: common/parts/catalogue.json)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_parts)


def cmd_parts(args: argparse.Namespace) -> int:
    from common.parts import DEFAULT_CATALOGUE, load_catalogue

    cat = load_catalogue(args.catalogue)
    rows = []
    for mid in cat.ids:
        model, spec = cat.get(mid), cat.spec(mid)
        sym = model.symmetry
        rows.append({"model_id": mid, "shape": spec.get("shape", "?"), "spec": spec,
                     "half_extents_m": [round(h, 6) for h in model.half_extents_m],
                     "symmetry": {"continuous_z": sym.continuous_z, "z_order": sym.z_order, "flip": sym.flip}})
    if args.json:
        print(json.dumps({"catalogue": str(args.catalogue or DEFAULT_CATALOGUE), "parts": rows}))
        return 0
    print(f"{'model id':<22} {'shape':<14} {'size [mm]':<22} symmetry")
    for r in rows:
        size = " x ".join(f"{2000 * h:.0f}" for h in r["half_extents_m"])
        s = r["symmetry"]
        sym = ("continuous about z" if s["continuous_z"] else f"{s['z_order']}-fold about z") + \
            (", end for end" if s["flip"] else "")
        print(f"{r['model_id']:<22} {r['shape']:<14} {size:<22} {sym}")
    return 0
