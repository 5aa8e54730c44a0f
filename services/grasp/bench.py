"""Grasp search figures for ``binpick bench planning`` (combined by ``services/path/bench.py``).

Scenes: recognition scan sets in the bench format (``--grasp-scans``: by default three simulated clutter sets,
``sim.scanset`` seeds 90000-90002 at 2 mm noise with their bin's walls, made on the spot; or a directory of
``.npz`` scan-set files (``sim/README.md``); clouds with the truth poses as the fitted objects, moved
to x = 540 mm in front of the robot),
and simulator scans (``sim.core.SimCore``: the paper scene and ``--grasp-piles`` seeded random piles in a
bin, settled by physics and scanned from the four viewpoints, table points included; the settled truth
poses as the fitted objects), and with ``--grasp-parts DIR`` the mesh parts of a catalogue directory beside
the paper's cylinder, each alone on the table in four poses (``scenes.mesh_requests``; a part without a
grasp set samples one at its first request, outside the median of the repeats). One grasp request per
object.

Figures per set: search time per object (median, p95) [ms] as served (stopping once enough grasps are
found) and its CPU time, the "no grasp" answers' time, candidates generated and checked, objects with a
grasp, and, from a second exhaustive pass that checks every candidate, the share rejected by each reason.
Timings are wall time on this machine (shared cores: read medians).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from common.errors import ConfigError
from common.messages.grasp import REJECTION_REASONS, GraspRequest
from common.progress import progress
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import bench_requests, mesh_requests, request

__all__ = ["SIMULATED", "add_arguments", "grasp_figures", "render", "run", "scan_files"]

SIMULATED = "sim"
"""``--grasp-scans`` value for the simulated clutter sets (``SIM_SEEDS`` at ``SIM_SIGMA_M``)."""
SIM_SEEDS = range(90000, 90003)
SIM_SIGMA_M = 0.002


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--grasp-scans", default=SIMULATED, metavar="DIR",
                        help="directory of scan-set .npz files (the bench format), 'sim' (default: three "
                        "simulated clutter sets, seeds 90000-90002 at 2 mm) or '' to skip")
    parser.add_argument("--grasp-repeat", type=int, default=3, help="timed runs per request (median kept)")
    parser.add_argument("--grasp-sim", action=argparse.BooleanOptionalAction, default=True,
                        help="also simulator scans: the paper scene and random piles (default: yes)")
    parser.add_argument("--grasp-piles", type=int, default=2, help="random piles of 6 objects [count]")
    parser.add_argument("--grasp-parts", default="", metavar="DIR",
                        help="a catalogue directory: each mesh part (and the paper's cylinder alike) alone on the "
                        "table in four poses (sets mesh_<part>, mesh_ref_cylinder; '' to skip)")


def scan_files(scans: str, tmp: Path) -> list[Path]:
    """The scan-set files ``--grasp-scans`` names (simulated ones written into ``tmp``)."""
    if not scans:
        return []
    if scans == SIMULATED:
        from sim.scanset import write_scansets

        return [p for p, _ in write_scansets("clutter", SIM_SEEDS, SIM_SIGMA_M, tmp)]
    files = sorted(Path(scans).glob("*.npz"))
    if not Path(scans).is_dir() or not files:
        raise ConfigError(f"--grasp-scans: no scan-set .npz files in '{scans}' (give a directory of them, "
                          f"'{SIMULATED}' for simulated ones, or '' to skip)")
    return files


def _sets(args: argparse.Namespace) -> dict[str, list[GraspRequest]]:
    sets: dict[str, list[GraspRequest]] = {}
    with tempfile.TemporaryDirectory(prefix="binpick-scans-") as tmp:
        for f in scan_files(getattr(args, "grasp_scans", SIMULATED), Path(tmp)):
            sets.setdefault(f.stem.rsplit("_", 1)[0], []).extend(bench_requests(f))
    if getattr(args, "grasp_sim", True):
        sets.update(_sim_sets(int(getattr(args, "grasp_piles", 2))))
    if getattr(args, "grasp_parts", ""):
        sets.update(mesh_requests(args.grasp_parts))
    return sets


def _sim_sets(n_piles: int) -> dict[str, list[GraspRequest]]:
    """Requests on simulator scans (empty when the simulator cannot be loaded)."""
    try:
        from common.messages.sim import ResetRequest, ScanRequest
        from sim.core import SimCore
        from sim.scene import paper_scene, random_pile_scene
    except ImportError:
        return {}
    core = SimCore()
    out: dict[str, list[GraspRequest]] = {}
    specs = [("sim_paper", paper_scene())] + [("sim_pile6", random_pile_scene(6, seed)) for seed in range(n_piles)]
    for name, spec in specs:
        reset = core.reset(ResetRequest(scene=spec))
        scan = core.scan(ScanRequest())
        if not (reset.ok and scan.ok):
            continue
        objs = [(o.name, o.model_id, o.T_base_object.to_matrix()) for o in reset.objects]
        out.setdefault(name, []).extend(request(o[0], objs, scan.points, {}, spec.bin) for o in objs)
    return out


def _pct(a: list[float], q: float) -> float | None:
    """The q-th percentile, or None (JSON null) for no values."""
    return float(np.percentile(a, q)) if a else None


def _f(v: float | None, fmt: str) -> str:
    """``v`` formatted, or a dash of the same width for None."""
    return format(v, fmt) if v is not None else format("-", fmt.split(".")[0])


def grasp_figures(args: argparse.Namespace) -> dict:
    """Figures per scene set and over all (see the module doc)."""
    cfg = GraspConfig()
    repeat = max(1, int(getattr(args, "grasp_repeat", 3)))
    out: dict = {"sets": {}, "config": {"max_grasps": cfg.reach.max_grasps, "ranking": cfg.reach.ranking}}
    all_t, all_cpu, all_fail_t = [], [], []
    for name, reqs in _sets(args).items():
        times, cpu, fail_t, cands, checked, ok = [], [], [], [], [], 0
        rejected = dict.fromkeys(REJECTION_REASONS, 0)
        n_full = 0
        for req in progress(reqs, f"grasp {name}", unit="object"):
            dts, cts = [], []
            for _ in range(repeat):
                t, c = time.perf_counter(), time.process_time()
                rep = plan_grasps(req, cfg)
                dts.append(time.perf_counter() - t)
                cts.append(time.process_time() - c)
            dt = float(np.median(dts)) * 1e3
            times.append(dt)
            cpu.append(float(np.median(cts)) * 1e3)
            (fail_t if not rep.ok else []).append(dt)
            ok += rep.ok
            cands.append(rep.n_candidates)
            checked.append(rep.n_candidates - rep.n_unchecked)
            full = plan_grasps(req.model_copy(update={"options": req.options.model_copy(
                update={"exhaustive": True})}), cfg)
            n_full += full.n_candidates
            for k, v in full.rejected.items():
                rejected[k] += v
        out["sets"][name] = {
            "objects": len(reqs), "with_grasp": ok, "time_ms_median": _pct(times, 50),
            "time_ms_p95": _pct(times, 95), "cpu_ms_median": _pct(cpu, 50), "no_grasp_ms_median": _pct(fail_t, 50),
            "no_grasp_ms_p95": _pct(fail_t, 95), "candidates_median": _pct(cands, 50),
            "checked_median": _pct(checked, 50),
            "rejected_share": {k: v / n_full for k, v in rejected.items() if v} if n_full else {},
        }
        all_t += times
        all_cpu += cpu
        all_fail_t += fail_t
    out["all"] = {"objects": len(all_t), "time_ms_median": _pct(all_t, 50), "time_ms_p95": _pct(all_t, 95),
                  "cpu_ms_median": _pct(all_cpu, 50),
                  "no_grasp_ms_median": _pct(all_fail_t, 50), "no_grasp_ms_p95": _pct(all_fail_t, 95)}
    return out


def run(args: argparse.Namespace) -> dict:
    return {"grasp": grasp_figures(args)}


def render(figures: dict) -> str:
    g = figures.get("grasp", figures)
    w = max([14, *(len(n) for n in g["sets"])])
    head = (f"{'grasp set':<{w}} {'obj':>4} {'ok':>4} {'ms med':>7} {'ms p95':>7} {'cpu med':>7} {'fail med':>8} "
            f"{'cands':>6} {'checked':>7}  rejected share (exhaustive)")
    lines = [head, "-" * len(head)]
    for name, s in g["sets"].items():
        share = ", ".join(f"{k} {v:.0%}" for k, v in sorted(s["rejected_share"].items(), key=lambda kv: -kv[1]))
        lines.append(f"{name:<{w}} {s['objects']:>4} {s['with_grasp']:>4} {_f(s['time_ms_median'], '>7.1f')} "
                     f"{_f(s['time_ms_p95'], '>7.1f')} {_f(s['cpu_ms_median'], '>7.1f')} "
                     f"{_f(s['no_grasp_ms_median'], '>8.1f')} {_f(s['candidates_median'], '>6.0f')} "
                     f"{_f(s['checked_median'], '>7.0f')}  {share}")
    a = g["all"]
    lines.append(f"{'all':<{w}} {a['objects']:>4} {'':>4} {_f(a['time_ms_median'], '>7.1f')} "
                 f"{_f(a['time_ms_p95'], '>7.1f')} {_f(a['cpu_ms_median'], '>7.1f')} "
                 f"{_f(a['no_grasp_ms_median'], '>8.1f')}")
    return "\n".join(lines)
