"""``binpick bench recognition DIR``: our method and the Open3D FPFH+RANSAC baseline, side by side, over the
shared scan-set format (../shared/bench/README.md). Sets are named by the file-name prefix before the last
``_`` (``paper_s1mm``, ``clutter_s2mm``, ...)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from common.errors import ConfigError
from common.messages.recognition import RecognizeRequest, Scan
from common.progress import progress
from services.recognition.config import RecognitionConfig
from services.recognition.core import prepare, recognize
from services.recognition.score import score_scene

__all__ = ["add_arguments", "render", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", metavar="DIR", help="directory of scan-set .npz files")
    parser.add_argument("--baseline", action=argparse.BooleanOptionalAction, default=True,
                        help="also run the Open3D FPFH + RANSAC + ICP baseline (default: yes)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of both methods")
    parser.add_argument("--mode", choices=["robust", "paper"], default="robust", help="our method's mode")


def _load(path: Path) -> dict:
    d = np.load(path, allow_pickle=False)
    return {"points": d["points"], "origins": d["origins"], "truth_T": d["truth_T"],
            "truth_model": [str(x) for x in d["truth_model"]], "models": json.loads(str(d["models"])),
            "sigma_m": float(d["sigma_m"])}


def _ours(scene: dict, seed: int, mode: str) -> tuple[list[tuple[str, np.ndarray, float]], float]:
    prepare(scene["models"], RecognitionConfig())  # model clouds are built once per process, untimed
    req = RecognizeRequest(scans=[Scan(points=scene["points"], origins=scene["origins"])],
                           model_ids=sorted(scene["models"]), models=scene["models"], seed=seed, mode=mode)
    t = time.perf_counter()
    rep = recognize(req, RecognitionConfig())
    dt = time.perf_counter() - t
    return [(d.model_id, d.T_base_object.to_matrix(), d.e_mm) for d in rep.detections], dt


def _baseline(scene: dict, seed: int) -> tuple[list[tuple[str, np.ndarray, float]], float]:
    from services.recognition.baseline import fpfh_ransac

    t = time.perf_counter()
    dets = fpfh_ransac(scene["points"], scene["origins"], scene["models"], seed)
    return dets, time.perf_counter() - t


def _summarise(rows: list[dict]) -> dict:
    truths = [t for r in rows for t in r["score"]["truths"]]
    found = [t for t in truths if t["found"]]
    te = np.array([t["t_mm"] for t in found]) if found else np.zeros(0)
    ae = np.array([t["axis_deg"] for t in found]) if found else np.zeros(0)
    times = np.array([r["time_s"] for r in rows])
    def pct(a, q):
        return (float(np.percentile(a, q)) if len(a) else float("nan"))
    return {"scenes": len(rows), "instances": len(truths), "found": len(found),
            "scenes_all_found": sum(all(t["found"] for t in r["score"]["truths"]) for r in rows),
            "false": sum(r["score"]["false"] for r in rows),
            "tight_share": sum(t["tight"] for t in truths) / max(1, len(truths)),
            "t_mm_median": pct(te, 50), "t_mm_p90": pct(te, 90), "axis_deg_median": pct(ae, 50),
            "axis_deg_p90": pct(ae, 90), "time_s_median": pct(times, 50), "time_s_p90": pct(times, 90),
            "top_first": sum(r["score"]["top_first"] for r in rows)}


def run(args: argparse.Namespace) -> dict:
    """Run both methods on every scene of ``args.dir``; JSON-able figures with every detection."""
    files = sorted(Path(args.dir).glob("*.npz"))
    if not files:
        raise ConfigError(f"no scan-set .npz files in '{args.dir}' (write some with: binpick scanset --kind paper "
                          f"--seeds 0:3 --sigma-mm 2 -o {args.dir})")
    methods = {"ours": lambda s: _ours(s, args.seed, getattr(args, "mode", "robust"))}
    if args.baseline:
        methods["baseline"] = lambda s: _baseline(s, args.seed)
    out: dict = {"dir": str(args.dir), "seed": args.seed, "methods": {}}
    for name, fn in methods.items():
        rows = []
        for f in progress(files, f"recognition ({name})", unit="scene"):
            sc = _load(f)
            dets, dt = fn(sc)
            shapes = {k: v.get("shape", "") for k, v in sc["models"].items()}
            truth = list(zip(sc["truth_model"], sc["truth_T"], strict=True))
            score = score_scene([(m, T) for m, T, _ in dets], truth, shapes)
            rows.append({"file": f.name, "set": f.stem.rsplit("_", 1)[0], "time_s": dt, "score": score,
                         "detections": [{"model_id": m, "T_base_object": T.tolist(), "e_mm": e}
                                        for m, T, e in dets]})
        sets = sorted({r["set"] for r in rows})
        out["methods"][name] = {"scenes": rows, "sets": {s: _summarise([r for r in rows if r["set"] == s])
                                                         for s in sets},
                                "all": _summarise(rows)}
    return out


def render(figures: dict) -> str:
    """The per-set table of the bench README, one row per (set, method)."""
    head = (f"{'set':<14}{'method':<10}{'found':>9}{'all-in':>8}{'false':>6}{'tight':>7}{'t med/p90 mm':>15}"
            f"{'ax med/p90 deg':>16}{'time med/p90 s':>16}{'top1':>6}")
    lines = [head, "-" * len(head)]
    sets = [*sorted({s for m in figures["methods"].values() for s in m["sets"]}), "all"]
    for s in sets:
        for name, m in figures["methods"].items():
            r = m["all"] if s == "all" else m["sets"][s]
            lines.append(f"{s:<14}{name:<10}{r['found']:>4}/{r['instances']:<4}{r['scenes_all_found']:>4}/"
                         f"{r['scenes']:<3}{r['false']:>6}{100 * r['tight_share']:>6.0f}%"
                         f"{r['t_mm_median']:>8.2f}/{r['t_mm_p90']:<6.2f}{r['axis_deg_median']:>9.2f}/"
                         f"{r['axis_deg_p90']:<6.2f}{r['time_s_median']:>9.3f}/{r['time_s_p90']:<6.3f}"
                         f"{r['top_first']:>3}/{r['scenes']}")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    p = argparse.ArgumentParser(prog="python -m services.recognition.bench")
    add_arguments(p)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    figs = run(a)
    sys.stdout.write((json.dumps(figs) if a.json else render(figs)) + "\n")
