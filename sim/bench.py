"""``binpick bench sim``: 4-view scan compute, execution real-time factor, random-pile settle time, peak memory.

Goals (issue 4): 4-view scan <= 50 ms compute; execution >= 10x real time; a random 10-object pile settled in
<= 5 s; sim process peak memory <= 1 GB. Everything runs in this process on the sim core (no bus).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from common.messages.sim import ResetRequest, ScanRequest
from common.progress import progress
from sim.config import SimConfig
from sim.core import SimCore
from sim.scene import random_pile_scene
from sim.scripted import pick_request, top_down_grasp_pose

__all__ = ["add_arguments", "render", "run"]

GOALS = {"scan_4view_compute_ms": 50.0, "execute_rtf": 10.0, "pile10_settle_wall_s": 5.0, "peak_rss_mb": 1024.0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scans", type=int, default=10, help="4-view scans to time")
    p.add_argument("--piles", type=int, default=3, help="random 10-object piles to settle (seeds 0..n-1)")
    p.add_argument("--noslip", type=int, default=None, help="override SimConfig.noslip_iterations")


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


def run(args: argparse.Namespace) -> dict:
    cfg = SimConfig() if args.noslip is None else SimConfig(noslip_iterations=args.noslip)
    core = SimCore(cfg)
    core.scan(ScanRequest())  # solves and caches the viewpoint sweeps (once per process)
    compute, wall, n_points = [], [], 0
    for _ in range(args.scans):
        t0 = time.perf_counter()
        rep = core.scan(ScanRequest())
        wall.append(time.perf_counter() - t0)
        compute.append(rep.compute_s)
        n_points = len(rep.points)
    rays = 4 * core.world.scene.lrf.lines_per_view * core.world.scene.lrf.n_rays
    w = core.world
    k = w.object_index("cyl_top")
    pick = pick_request(w.robot.q, top_down_grasp_pose(w.object_poses()[k]), "cyl_top", hold_s=2.0)
    ex = core.execute(pick)
    settle_wall, settle_sim, settled = [], [], 0
    for seed in progress(range(args.piles), "settling piles", unit="pile"):
        t0 = time.perf_counter()
        rep = core.reset(ResetRequest(scene=random_pile_scene(10, seed)))
        settle_wall.append(time.perf_counter() - t0)
        settle_sim.append(rep.settle_time_s)
        settled += int(rep.settled)
    pile_rtf = float("nan")
    if args.piles > 0:  # a pick of the topmost object of the last pile: execution with many contacts
        w = core.world
        P = w.object_poses()
        k = int(np.argmax(P[:, 2, 3]))
        try:
            ep = core.execute(pick_request(w.robot.q, top_down_grasp_pose(P[k]), w.object_names[k], hold_s=2.0))
            pile_rtf = ep.duration_s / ep.wall_time_s
        except ValueError:  # out of reach for the scripted pick: no figure
            pass
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "scan_4view_compute_ms": 1e3 * _pct(compute, 50),
        "scan_4view_compute_p90_ms": 1e3 * _pct(compute, 90),
        "scan_4view_call_ms": 1e3 * _pct(wall, 50),
        "scan_points": n_points,
        "scan_rays": rays,
        "execute_rtf": ex.duration_s / ex.wall_time_s if ex.wall_time_s > 0 else float("inf"),
        "execute_sim_s": ex.duration_s,
        "execute_rtf_pile10": pile_rtf,
        "execute_held": ex.held,
        "execute_lifted_mm": 1e3 * ex.lifted_m,
        "pile10_settle_wall_s": max(settle_wall) if settle_wall else float("nan"),
        "pile10_settle_wall_median_s": _pct(settle_wall, 50),
        "pile10_settle_sim_median_s": _pct(settle_sim, 50),
        "pile10_settled": f"{settled}/{args.piles}",
        "peak_rss_mb": peak_mb,
        "noslip_iterations": cfg.noslip_iterations,
    }


def render(fig: dict) -> str:
    rows = [("4-view scan compute (median / p90)",
             f"{fig['scan_4view_compute_ms']:.1f} / {fig['scan_4view_compute_p90_ms']:.1f} ms",
             fig["scan_4view_compute_ms"] <= GOALS["scan_4view_compute_ms"]),
            ("4-view scan call incl. reply", f"{fig['scan_4view_call_ms']:.1f} ms", None),
            ("points / rays per 4-view scan", f"{fig['scan_points']} / {fig['scan_rays']}", None),
            ("execution real-time factor", f"{fig['execute_rtf']:.1f}x over {fig['execute_sim_s']:.1f} s "
             f"(held {fig['execute_held']}, lifted {fig['execute_lifted_mm']:.0f} mm)",
             fig["execute_rtf"] >= GOALS["execute_rtf"]),
            ("execution real-time factor, 10-object pile", f"{fig['execute_rtf_pile10']:.1f}x",
             fig["execute_rtf_pile10"] >= GOALS["execute_rtf"]),
            ("random 10-object pile settle (worst wall)",
             f"{fig['pile10_settle_wall_s']:.2f} s (median physics {fig['pile10_settle_sim_median_s']:.2f} s, "
             f"settled {fig['pile10_settled']})", fig["pile10_settle_wall_s"] <= GOALS["pile10_settle_wall_s"]),
            ("peak memory (RSS)", f"{fig['peak_rss_mb']:.0f} MB", fig["peak_rss_mb"] <= GOALS["peak_rss_mb"])]
    width = max(len(r[0]) for r in rows)
    lines = [f"sim bench (noslip_iterations={fig['noslip_iterations']})"]
    for name, value, ok in rows:
        mark = "" if ok is None else ("  ok" if ok else "  MISSED")
        lines.append(f"  {name:<{width}}  {value}{mark}")
    return "\n".join(lines)
