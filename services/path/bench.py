"""``binpick bench planning [--json]``: path planning speed and success, the paper's method against OMPL.

Queries are synthetic (``services.path.scenarios``): the paper's scene and seeded piles of 3-5 lying
cylinders; one in four with a blocker (cubes of cloud points) on the direct waiting -> pre-grasp route, one
in four with blockers on every route of the paper's method (direct and each sub-target),
a top grasp on the highest object. Figures:
- ``plans``: whole ``plan_path`` calls (every segment, timed trajectory) with the paper's method only: success,
  the planner needed (direct / sub_target), median and p90 wall time [ms], per stage; the goal is a median
  <= 10 ms for direct or sub-target plans (2 shared cores: medians, re-measure side by side). The queries it
  could not plan are planned again with the OMPL fallback allowed (``failed_then_fallback``).
- ``routes``: the waiting posture -> pre-grasp route of the same queries, side by side on the same checker:
  the paper's route search (direct, each sub-target, pairs), the same then the OMPL RRTConnect fallback
  bounded at ``--fallback-time`` s (success rate reported), and plain OMPL RRTConnect alone.
- ``grasp``: the grasp engineer's figures (``services.grasp.bench.grasp_figures``) when that module exists.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from common.progress import progress
from common.robot import Q_WAIT
from services.path.config import PathConfig
from services.path.core import plan_path
from services.path.fallback import rrt_connect
from services.path.inputs import default_catalogue, ik_branches, resolve
from services.path.pick import Refusal, line_segment
from services.path.routes import search_route
from services.path.scenarios import paper_objects, random_objects, route_blockers, scenario_request
from services.path.scene import approach_checker, build_world, transit_checker
from services.path.sequence import grasp_frames

__all__ = ["add_arguments", "render", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--queries", type=int, default=24, help="synthetic queries (scenes) [count]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the scenes and of OMPL")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per plan (median kept)")
    parser.add_argument("--fallback-time", type=float, default=1.0, help="OMPL time bound per plan (all its "
                        "legs) [s]")
    parser.add_argument("--grasp", action=argparse.BooleanOptionalAction, default=True,
                        help="include the grasp planner's figures (default: yes)")
    try:
        from services.grasp import bench as grasp_bench
    except ImportError:
        return
    if hasattr(grasp_bench, "add_arguments"):
        grasp_bench.add_arguments(parser)


def _queries(n: int, seed: int, cfg: PathConfig):
    """(name, PathRequest) pairs: the paper scene, then seeded piles; every other one with a blocker."""
    cat = default_catalogue(None)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        objs = paper_objects() if i % 6 == 0 else random_objects(int(rng.integers(3, 6)), seed * 1000 + i)
        target = max(objs, key=lambda o: o.T_base_object.position_m[2]).object_id
        extra = None
        if i % 2 == 1:  # blocked: the direct route (1 in 4), or every route of the paper's method (1 in 4)
            extra = route_blockers(scenario_request(objs, target, cat), cfg, rng, every_route=i % 4 == 3)
        out.append((f"q{i}{'' if extra is None else '_all_blocked' if i % 4 == 3 else '_blocked'}",
                    scenario_request(objs, target, cat, extra_points=extra, allow_fallback=False)))
    return out


def _pct(a, q: float) -> float:
    return float(np.percentile(a, q)) if len(a) else float("nan")


def _stats(times_s: list[float], ok: list[bool]) -> dict:
    t_ok = [t * 1e3 for t, k in zip(times_s, ok, strict=True) if k]
    return {"queries": len(ok), "success": int(sum(ok)), "success_rate": float(np.mean(ok)) if ok else 0.0,
            "ms_median": _pct(t_ok, 50), "ms_p90": _pct(t_ok, 90), "ms_max": max(t_ok) if t_ok else float("nan"),
            "ms_median_all": _pct([t * 1e3 for t in times_s], 50)}


def _plan_figures(queries, cfg: PathConfig, repeat: int) -> dict:
    cat = default_catalogue(None)
    rows = []
    for name, req in progress(queries, "planning queries", unit="query"):
        dts, cpu, rep = [], [], None
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            rep = plan_path(req, cfg, cat)
            dts.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        rows.append({"name": name, "ok": rep.ok, "planner": rep.planner if rep.ok else "none",
                     "ms": float(np.median(dts)) * 1e3, "cpu_ms": float(np.median(cpu)) * 1e3,
                     "n_checked": rep.n_checked,
                     "stages_ms": {k: v * 1e3 for k, v in rep.timings.model_dump().items()}})
    out: dict = {"queries": len(rows), "ok": sum(r["ok"] for r in rows)}
    for planner in ("direct", "sub_target", "none"):
        sel = [r for r in rows if r["planner"] == planner]
        out[planner] = {"count": len(sel), "ms_median": _pct([r["ms"] for r in sel], 50),
                        "ms_p90": _pct([r["ms"] for r in sel], 90),
                        "cpu_ms_median": _pct([r["cpu_ms"] for r in sel], 50),
                        "checked_median": _pct([r["n_checked"] for r in sel], 50)}
    fb_t, fb_ok = [], []  # the failed ones again, the OMPL fallback allowed
    for (_, req), r in zip(queries, rows, strict=True):
        if not r["ok"]:
            t = time.perf_counter()
            rep = plan_path(req.model_copy(update={"allow_fallback": True}), cfg, cat)
            fb_t.append(time.perf_counter() - t)
            fb_ok.append(rep.ok)
    out["failed_then_fallback"] = _stats(fb_t, fb_ok)
    okr = [r for r in rows if r["ok"]]
    out["paper_ms_median"] = _pct([r["ms"] for r in okr], 50)
    out["paper_cpu_ms_median"] = _pct([r["cpu_ms"] for r in okr], 50)
    keys = okr[0]["stages_ms"] if okr else {}
    out["stages_ms_median"] = {k: _pct([r["stages_ms"][k] for r in okr], 50) for k in keys}
    return out


def _route_query(req, cfg: PathConfig):
    """(start, goal, checker, vias) of the waiting -> pre-grasp route, the goal the least-phi_s pre-grasp
    whose straight approach is free; None if there is none."""
    cat = default_catalogue(None)
    res = resolve(req, cfg.sub_targets, cfg.T_base_place.to_matrix(), cfg.q_wait, cat)
    world = build_world(np.asarray(req.cloud), req.objects, req.target_id, cat, cfg)
    g = req.grasps[0]
    _, T_pre, a = grasp_frames(g)
    app = approach_checker(world, g.opening_m, cfg)
    transit = transit_checker(world, g.opening_m, cfg)
    for b, q_pre, _ in ik_branches(T_pre, Q_WAIT):
        seg = line_segment("approach", q_pre, T_pre, a, g.pregrasp_distance_m, app, cfg, b)
        if not isinstance(seg, Refusal) and not transit.check(q_pre).collides:
            return Q_WAIT, q_pre, transit, res.vias
    return None


def _route_figures(queries, cfg: PathConfig, fallback_s: float, seed: int) -> dict:
    paper_t, paper_ok, both_t, both_ok, plain_t, plain_ok, fb_t, fb_ok, hard_t, hard_ok = ([] for _ in range(10))
    paper_cost, plain_cost = [], []
    for k, (_, req) in enumerate(progress(queries, "route queries", unit="query")):
        q = _route_query(req, cfg)
        if q is None:
            continue
        start, goal, chk, vias = q
        t = time.perf_counter()
        found = search_route(start, goal, chk, vias, cfg.joint_step_rad, cfg.tcp_step_m, cfg.use_sub_target_pairs)
        t_paper = time.perf_counter() - t
        paper_t.append(t_paper)
        paper_ok.append(found.route is not None)
        t_both = t_paper
        if found.route is None:
            fb = rrt_connect(start, goal, chk, fallback_s, seed + k, cfg.joint_step_rad, cfg.tcp_step_m)
            fb_t.append(fb.elapsed_s)
            fb_ok.append(fb.route is not None)
            t_both += fb.elapsed_s
            both_ok.append(fb.route is not None)
        else:
            both_ok.append(True)
            paper_cost.append(found.route.cost_rad)
        both_t.append(t_both)
        plain = rrt_connect(start, goal, chk, fallback_s, seed + k, cfg.joint_step_rad, cfg.tcp_step_m)
        plain_t.append(plain.elapsed_s)
        plain_ok.append(plain.route is not None)
        if found.route is None:
            hard_t.append(plain.elapsed_s)
            hard_ok.append(plain.route is not None)
        if plain.route is not None and found.route is not None:
            plain_cost.append(plain.route.cost_rad)
    return {"paper": _stats(paper_t, paper_ok), "paper_then_fallback": _stats(both_t, both_ok),
            "fallback_only_where_paper_failed": _stats(fb_t, fb_ok), "plain_rrt_connect": _stats(plain_t, plain_ok),
            "plain_rrt_connect_where_paper_failed": _stats(hard_t, hard_ok),
            "cost_rad_median": {"paper": _pct(paper_cost, 50), "plain_rrt_connect": _pct(plain_cost, 50)},
            "fallback_time_bound_s": fallback_s}


def run(args: argparse.Namespace) -> dict:
    cfg = PathConfig(fallback_time_s=args.fallback_time, fallback_plan_s=args.fallback_time)  # 1 s a plan
    queries = _queries(args.queries, args.seed, cfg)
    plan_path(queries[0][1], cfg, default_catalogue(None))  # warm caches and imports
    figures = {"plans": _plan_figures(queries, cfg, max(1, args.repeat)),
               "routes": _route_figures(queries, cfg, args.fallback_time, args.seed)}
    if getattr(args, "grasp", True):
        try:
            from services.grasp.bench import grasp_figures
        except ImportError:
            grasp_figures = None
        if grasp_figures is not None:
            figures["grasp"] = grasp_figures(args)
    return figures


def render(figures: dict) -> str:
    p = figures["plans"]
    lines = [f"plan_path, paper's method: {p['ok']}/{p['queries']} planned, median {p['paper_ms_median']:.1f} ms "
             f"(cpu {p['paper_cpu_ms_median']:.1f} ms)",
             f"{'planner':<12} {'count':>5} {'ms med':>7} {'ms p90':>7} {'cpu med':>7} {'checked':>7}"]
    for k in ("direct", "sub_target", "none"):
        s = p[k]
        lines.append(f"{k:<12} {s['count']:>5} {s['ms_median']:>7.1f} {s['ms_p90']:>7.1f} {s['cpu_ms_median']:>7.1f} "
                     f"{s['checked_median']:>7.0f}")
    f = p["failed_then_fallback"]
    lines.append(f"not planned by the paper's method, again with the OMPL fallback: {f['success']}/{f['queries']} "
                 f"planned, median {f['ms_median']:.0f} ms, max {f['ms_max']:.0f} ms")
    lines.append("stages (ms, median): " + ", ".join(f"{k[:-2]} {v:.2f}" for k, v in p["stages_ms_median"].items()))
    r = figures["routes"]
    bound = r["fallback_time_bound_s"]
    lines += ["", f"waiting -> pre-grasp routes (same queries, same checker; OMPL bound {bound} s)",
              f"{'method':<38} {'ok':>7} {'rate':>5} {'ms med':>7} {'ms p90':>7} {'ms max':>7}"]
    for k in ("paper", "paper_then_fallback", "fallback_only_where_paper_failed", "plain_rrt_connect",
              "plain_rrt_connect_where_paper_failed"):
        s = r[k]
        lines.append(f"{k:<38} {s['success']:>3}/{s['queries']:<3} {s['success_rate']:>5.0%} {s['ms_median']:>7.1f} "
                     f"{s['ms_p90']:>7.1f} {s['ms_max']:>7.1f}")
    c = r["cost_rad_median"]
    lines.append(f"joint travel, median [rad]: paper {c['paper']:.2f}, plain RRTConnect {c['plain_rrt_connect']:.2f}")
    if "grasp" in figures:
        try:
            from services.grasp.bench import render as grasp_render

            lines += ["", grasp_render(figures["grasp"])]
        except ImportError:
            pass
    return "\n".join(lines)
