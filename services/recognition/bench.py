"""``binpick bench recognition DIR``: our method and the Open3D FPFH+RANSAC baseline, side by side, over the
shared scan-set format (``sim.scanset``). Sets are named by the file-name prefix before the last ``_``
(``paper_s1mm``, ``clutter_s2mm``, ...).

``binpick bench recognition --catalogue DIR --models A,B [--piles N --objects M --seed S]``: the same on piles
the sim pours and scans as the cell does (``sim.pilescan``): N piles of M of each part, and N mixed piles when
there are several; only the visible parts (a quarter of the surface scanned) count as ones to find; a part
that is not a primitive is scored by its MSSD (BOP; ADD-S and the symmetric rotation error reported)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from common.errors import ConfigError
from common.messages.recognition import RecognizeRequest, Scan
from common.parts.arguments import add_catalogue_arguments, catalogue_from_args
from common.progress import progress
from services.recognition.config import RecognitionConfig
from services.recognition.core import prepare, recognize
from services.recognition.score import score_scene

__all__ = ["add_arguments", "render", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", metavar="DIR", nargs="?", default=None,
                        help="directory of scan-set .npz files (or --models: piles made by the sim)")
    add_catalogue_arguments(parser)
    parser.add_argument("--piles", type=int, default=3, help="--models: piles per set")
    parser.add_argument("--objects", type=int, default=6, help="--models: parts per pile")
    parser.add_argument("--baseline", action=argparse.BooleanOptionalAction, default=True,
                        help="also run the Open3D FPFH + RANSAC + ICP baseline (default: yes)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of both methods")
    parser.add_argument("--mode", choices=["robust", "paper"], default="robust", help="our method's mode")


def _load(path: Path) -> dict:
    d = np.load(path, allow_pickle=False)
    return {"points": d["points"], "origins": d["origins"], "truth_T": d["truth_T"],
            "truth_model": [str(x) for x in d["truth_model"]], "models": json.loads(str(d["models"])),
            "sigma_m": float(d["sigma_m"])}


def _ours(scene: dict, seed: int, mode: str) -> tuple[list[tuple[str, np.ndarray, float]], float, dict]:
    prepare(scene["models"], RecognitionConfig())  # model clouds are built once per process, untimed
    req = RecognizeRequest(scans=[Scan(points=scene["points"], origins=scene["origins"])],
                           model_ids=sorted(scene["models"]), models=scene["models"], seed=seed, mode=mode,
                           crop_min_m=scene.get("crop_min_m"), crop_max_m=scene.get("crop_max_m"))
    t = time.perf_counter()
    rep = recognize(req, RecognitionConfig())
    dt = time.perf_counter() - t
    return ([(d.model_id, d.T_base_object.to_matrix(), d.e_mm) for d in rep.detections], dt,
            rep.timings.model_dump())


def _baseline(scene: dict, seed: int) -> tuple[list[tuple[str, np.ndarray, float]], float, dict]:
    """The peer on the same cloud: a pile scan's points inside the crop box and above the table band (what
    the cell hands the planners), the scan sets' as they are."""
    from services.recognition.baseline import fpfh_ransac

    pts, org = scene["points"], scene["origins"]
    if scene.get("crop_min_m") is not None:
        lo, hi = np.asarray(scene["crop_min_m"]), np.asarray(scene["crop_max_m"])
        keep = np.all((pts >= lo) & (pts <= hi), axis=1) & (pts[:, 2] > 0.012)
        pts, org = pts[keep], org[keep]
    t = time.perf_counter()
    dets = fpfh_ransac(pts, org, scene["models"], seed)
    return dets, time.perf_counter() - t, {}


def _summarise(rows: list[dict]) -> dict:
    truths = [t for r in rows for t in r["score"]["truths"] if t.get("visible", True)]
    found = [t for t in truths if t["found"]]

    def pct(a, q):
        return float(np.percentile(a, q)) if len(a) else float("nan")

    def col(key):
        return np.array([t[key] for t in found if key in t])

    times = np.array([r["time_s"] for r in rows])
    stages = {k: pct([r["stages"][k] for r in rows if k in r.get("stages", {})], 50)
              for k in ("preprocess_s", "hypotheses_s", "coarse_s", "fine_s", "select_s")}
    return {"scenes": len(rows), "instances": len(truths), "found": len(found),
            "scenes_all_found": sum(all(t["found"] for t in r["score"]["truths"] if t.get("visible", True))
                                    for r in rows),
            "false": sum(r["score"]["false"] for r in rows),
            "tight_share": sum(t["tight"] for t in truths) / max(1, len(truths)),
            "t_mm_median": pct(col("t_mm"), 50), "t_mm_p90": pct(col("t_mm"), 90),
            "axis_deg_median": pct(col("axis_deg"), 50), "axis_deg_p90": pct(col("axis_deg"), 90),
            "mssd_mm_median": pct(col("mssd_mm"), 50), "adds_mm_median": pct(col("adds_mm"), 50),
            "rot_deg_median": pct(col("rot_deg"), 50),
            "time_s_median": pct(times, 50), "time_s_p90": pct(times, 90),
            "stage_s_median": {k: v for k, v in stages.items() if v == v},
            "top_first": sum(r["score"]["top_first"] for r in rows)}


def _scan_set_scenes(directory: Path):
    for f in sorted(directory.glob("*.npz")):
        yield f.name, f.stem.rsplit("_", 1)[0], _load(f)


def _pile_scenes(args: argparse.Namespace):
    """(name, set, scene) of generated piles: ``--piles`` of ``--objects`` of each model, then mixed."""
    from sim.core import SimCore
    from sim.pilescan import VISIBLE_SHARE, pile_scan

    catalogue, _, models = catalogue_from_args(args)
    core = SimCore(catalogue=catalogue)
    sets = [(m, (m,)) for m in models] + ([("mixed", tuple(models))] if len(models) > 1 else [])
    for set_name, ms in sets:
        for i in range(args.piles):
            p = pile_scan(catalogue, ms, args.objects, args.seed + i, core)
            yield f"{p.name}", set_name, {
                "points": p.points, "origins": p.origins, "truth_T": p.truth_T,
                "truth_model": [str(x) for x in p.truth_model], "models": json.loads(p.models),
                "visible": [bool(v >= VISIBLE_SHARE) for v in p.truth_visible], "crop_min_m": p.crop_min_m,
                "crop_max_m": p.crop_max_m, "catalogue": catalogue}


def run(args: argparse.Namespace) -> dict:
    """Run both methods on every scene (``args.dir``'s scan sets, or the piles of ``--models``); JSON-able
    figures with every detection."""
    if getattr(args, "models", None):
        scenes = list(_pile_scenes(args))
    elif args.dir:
        directory = Path(args.dir)
        if not directory.is_dir():
            raise ConfigError(f"no scan-set .npz files in '{directory}': no such directory (write some with: "
                              f"binpick scanset --kind paper --seeds 0:3 --sigma-mm 2 -o {directory})")
        scenes = list(_scan_set_scenes(directory))
        if not scenes:
            raise ConfigError(f"no scan-set .npz files in '{directory}' (write some with: binpick scanset --kind paper "
                              f"--seeds 0:3 --sigma-mm 2 -o {directory})")
    else:
        raise ConfigError("bench recognition needs a DIR of scan sets or --models A,B (piles the sim makes)")
    methods = {"ours": lambda s: _ours(s, args.seed, getattr(args, "mode", "robust"))}
    if args.baseline:
        methods["baseline"] = lambda s: _baseline(s, args.seed)
    out: dict = {"dir": str(args.dir), "models": getattr(args, "models", None), "seed": args.seed, "methods": {}}
    for name, fn in methods.items():
        rows = []
        for scene_name, set_name, sc in progress(scenes, f"recognition ({name})", unit="scene"):
            dets, dt, stages = fn(sc)
            shapes = {k: v.get("shape", "") for k, v in sc["models"].items()}
            truth = list(zip(sc["truth_model"], sc["truth_T"], strict=True))
            meshes = {m: sc["catalogue"].get(m) for m in shapes} if "catalogue" in sc else None
            score = score_scene([(m, T) for m, T, _ in dets], truth, shapes, meshes)
            for t, vis in zip(score["truths"], sc.get("visible", [True] * len(truth)), strict=True):
                t["visible"] = vis
            rows.append({"file": scene_name, "set": set_name, "time_s": dt, "stages": stages, "score": score,
                         "detections": [{"model_id": m, "T_base_object": T.tolist(), "e_mm": e}
                                        for m, T, e in dets]})
        sets = sorted({r["set"] for r in rows})
        out["methods"][name] = {"scenes": rows, "sets": {s: _summarise([r for r in rows if r["set"] == s])
                                                         for s in sets},
                                "all": _summarise(rows)}
    return out


def render(figures: dict) -> str:
    """The per-set table, one row per (set, method); parts scored by MSSD show it (and ADD-S) instead of the
    axis error."""
    meshes = any(r["mssd_mm_median"] == r["mssd_mm_median"] for m in figures["methods"].values()
                 for r in m["sets"].values())
    err = f"{'mssd/adds mm':>16}" if meshes else f"{'ax med/p90 deg':>16}"
    head = (f"{'set':<14}{'method':<10}{'found':>9}{'all-in':>8}{'false':>6}{'tight':>7}{'t med/p90 mm':>15}"
            f"{err}{'time med/p90 s':>16}{'top1':>6}")
    lines = [head, "-" * len(head)]
    sets = [*sorted({s for m in figures["methods"].values() for s in m["sets"]}), "all"]
    for s in sets:
        for name, m in figures["methods"].items():
            r = m["all"] if s == "all" else m["sets"][s]
            e = (f"{r['mssd_mm_median']:>9.2f}/{r['adds_mm_median']:<6.2f}" if meshes else
                 f"{r['axis_deg_median']:>9.2f}/{r['axis_deg_p90']:<6.2f}")
            lines.append(f"{s:<14}{name:<10}{r['found']:>4}/{r['instances']:<4}{r['scenes_all_found']:>4}/"
                         f"{r['scenes']:<3}{r['false']:>6}{100 * r['tight_share']:>6.0f}%"
                         f"{r['t_mm_median']:>8.2f}/{r['t_mm_p90']:<6.2f}{e}"
                         f"{r['time_s_median']:>9.3f}/{r['time_s_p90']:<6.3f}{r['top_first']:>3}/{r['scenes']}")
    st = figures["methods"].get("ours", {}).get("all", {}).get("stage_s_median")
    if st:
        lines.append("ours, stage medians [s]: " + ", ".join(f"{k[:-2]} {v:.3f}" for k, v in st.items()))
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    p = argparse.ArgumentParser(prog="python -m services.recognition.bench")
    add_arguments(p)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    figs = run(a)
    sys.stdout.write((json.dumps(figs) if a.json else render(figs)) + "\n")
