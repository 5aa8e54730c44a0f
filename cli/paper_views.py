"""The views of ``binpick paper``: the session's Rerun view (``common.view.convert``), Fig. 14 as a figure
recording of its own (the first scan with the paper method's lowest-e fit on the upper object, on a lower one
and of a local minimum), and PNGs of Figs. 14-17 through the headless Rerun viewer (Figs. 15-17: the session
at the end of each target's pick, its fit, grasp, path and the arm holding it)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from common.errors import BinpickError
from common.messages.cell import RunReply
from common.messages.sim import ScanReply

__all__ = ["write_views"]

_PANELS = (("fig14a_upper", "example_upper", "(a) matched", (40, 200, 60)),
           ("fig14b_lower", "example_lower", "(b) matched", (40, 200, 60)),
           ("fig14c_unmatched", "example_unmatched", "(c) unmatched", (230, 60, 50)))
_PICK_FIGS = ("fig15_first", "fig16_second", "fig17_third")


def _fig14_panels(cloud: np.ndarray, cycle, methods: tuple[str, ...]):
    from common.view.figures import FigureObject, Panel
    from services.recognition.fig14 import fig14_counts

    method = next((m for m in methods if cycle.replies[m].fits), None)
    if method is None:  # the improved method alone: its detections are its results
        dets = cycle.replies[methods[0]].detections
        return methods[0], [Panel("fig14_detections", cloud, tuple(
            FigureObject(d.model_id, d.T_base_object.to_matrix(), f"e = {d.e_mm:.1f} mm") for d in dets))]
    fits = cycle.replies[method].fits
    counts, placed = fig14_counts(fits, cycle.truth)
    panels = []
    for name, field, label, color in _PANELS:
        i = getattr(counts, field)
        if i >= 0:
            f = fits[i]
            p = placed[i]
            text = f"{label} e = {f.e_mm:.1f} mm ({p.truth}: {p.t_mm:.0f} mm, {p.axis_deg:.0f} deg)"
            panels.append(Panel(name, cloud, (FigureObject(f.model_id, f.T_base_object.to_matrix(), text, color),)))
    return method, panels


def _pick_moments(run: RunReply, states: list) -> list[tuple[str, int]]:
    """For each picked target in order, the end of its pick (the held object lifted)."""
    out = []
    picked = [p.held for p in run.picks if p.result == "picked" and p.held]
    for fig, name in zip(_PICK_FIGS, picked, strict=False):
        stamp = next((s for s, _, held, lifted in sorted(states, key=lambda s: s[0]) if held == name and lifted > 0),
                     None)
        if stamp is not None:
            out.append((fig, stamp))
    return out


def _snap(rrd: str, out_dir: Path, moments: list[tuple[str, int]], end_name: str | None) -> list[str]:
    """Shots of ``rrd`` at ``moments`` and at its end (named ``end_name``; None: not kept), as
    ``out_dir/<name>.png``."""
    from common.view import snapshot

    shots = snapshot(rrd, out_dir, moments, max_shots=len(moments) + 1)
    kept = []
    for shot in shots:
        label = shot.stem[len(Path(rrd).stem) + 1:]
        if label == "end" and end_name is None:
            shot.unlink()
            continue
        target = shot.with_name(f"{end_name if label == 'end' else label}.png")
        shot.replace(target)
        kept.append(str(target))
    return kept


def write_views(mcap: Path, scan0: ScanReply, cycle0, run: RunReply, states: list, methods: tuple[str, ...],
                png: bool = True, say=lambda text: print(text, file=sys.stderr, flush=True)) -> dict:
    """Write the views beside the MCAP; returns their paths (and why the pictures are missing, if they are).
    ``say(text)`` reports progress."""
    from common.view import convert
    from common.view.figures import write_figure

    say("  writing the Rerun views")
    st = convert(mcap)
    pts = np.asarray(scan0.points)
    # the pile: above the table band, within 0.2 m of the paper's x = 540 mm, y = 0
    cloud = pts[(pts[:, 2] > 0.012) & (np.abs(pts[:, 1]) < 0.2) & (np.abs(pts[:, 0] - 0.54) < 0.2)]
    method, panels = _fig14_panels(cloud, cycle0, methods)
    fig_rrd = mcap.with_name(mcap.stem + "_fig14.rrd")
    fig_moments = write_figure(fig_rrd, f"Fig. 14: {method} recognition, first scan", panels)
    out = {"rerun_view": st.path, "fig14_view": str(fig_rrd)}
    if not png:
        return out
    out_dir = mcap.with_name(mcap.stem + "_figures")
    say(f"  saving Figs. 14-17 as PNGs in {out_dir} (headless Rerun viewer)")
    try:
        # the last panel is what the figure shows at its end: the end shot is that panel (one shot fewer)
        shots = _snap(str(fig_rrd), out_dir, fig_moments[:-1], fig_moments[-1][0]) if fig_moments else []
        shots += _snap(st.path, out_dir, _pick_moments(run, states), "session_end")
        out["pictures"] = shots
    except BinpickError as exc:  # the tables stand without the pictures; say why they are missing
        out["pictures_error"] = str(exc)
        print(f"binpick: no pictures: {exc}", file=sys.stderr)
    return out
