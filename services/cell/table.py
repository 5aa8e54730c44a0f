"""The demo's report (pure): one row per pick attempt, as the paper's Table 1 gives poses, and a summary."""

from __future__ import annotations

from common.messages.cell import RunReply
from services.cell.cycle import cycle_figures

__all__ = ["render_session"]


def render_session(r: RunReply) -> str:
    head = (f"{'#':>2} {'try':>3} {'model':<18} {'x':>6} {'y':>6} {'z':>6} {'th_x':>6} {'th_y':>6} {'th_z':>6} "
            f"{'e':>5} {'pattern':<10} {'phi_s':>6} {'scan':>5} {'recog':>5} {'grasp':>5} {'path':>5} "
            f"{'pick':>5} {'place':>5}  result")
    units = (f"{'':>2} {'':>3} {'':<18} {'[mm]':>6} {'[mm]':>6} {'[mm]':>6} {'[deg]':>6} {'[deg]':>6} {'[deg]':>6} "
             f"{'[mm]':>5} {'':<10} {'[rad]':>6} {'[s]':>5} {'[s]':>5} {'[s]':>5} {'[s]':>5} {'[s]':>5} {'[s]':>5}")
    rows = [head, units]
    for p in r.picks:
        t = p.times
        x, y, z = p.xyz_mm
        a, b, c = p.rpy_deg
        res = p.result + (f" ({p.reason})" if p.reason else "") + (f" contacts: {', '.join(p.contacts)}"
                                                                  if p.contacts else "")
        rows.append(f"{p.cycle:>2} {p.attempt:>3} {p.model_id:<18} {x:>6.0f} {y:>6.0f} {z:>6.0f} {a:>6.0f} {b:>6.0f} "
                    f"{c:>6.0f} {p.e_mm:>5.1f} {p.pattern or '-':<10} {p.phi_s_rad:>6.2f} {t.scan_s:>5.2f} "
                    f"{t.recognize_s:>5.2f} {t.grasp_s:>5.2f} {t.path_s:>5.2f} {t.pick_s:>5.2f} {t.place_s:>5.2f}  "
                    f"{res}")
    compute = [p.times.compute_s for p in r.picks if p.result == "picked"]
    med = sorted(compute)[len(compute) // 2] if compute else 0.0
    rows += ["",
             f"picked {r.picked} of {r.objects_in_scene or '?'} objects in {r.attempts} executed attempts "
             f"({r.unplanned} targets without a grasp or path) over {r.cycles} cycles, {r.wall_s:.1f} s wall; "
             f"contacts with non-targets: {r.contacts_non_target}",
             f"compute per pick (recognize + grasp + path), median: {med:.2f} s"]
    if r.cycle_times:
        f = cycle_figures([r.cycle_times])
        rows += [f"cycle per pick (robot time + compute waited for): median {f['cycle_s']['median']:.2f} s, p90 "
                 f"{f['cycle_s']['p90']:.2f} s; {f['picks_per_hour']:.0f} picks/h",
                 "  by phase, medians [s]: " + ", ".join(f"{k} {v:.2f}"
                                                          for k, v in f["cycle_phase_median_s"].items())]
    rows.append(f"stopped: {r.stop_reason}")
    if r.waits:
        rows.append("waited for: " + "; ".join(r.waits))
    return "\n".join(rows)
