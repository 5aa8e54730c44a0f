"""Mappings of the cell's events: phase timings as plots, progress as text."""

from __future__ import annotations

import rerun as rr

from common.messages.cell import CellEvent
from common.view.convert import ViewContext, mapper


@mapper("binpick.CellEvent")
def cell_event(rec: rr.RecordingStream, m: CellEvent, ctx: ViewContext) -> None:
    if m.kind == "phase" and m.phase:
        rec.log(f"timings/phase/{m.phase}", rr.Scalars(m.duration_s * 1e3))
    text = m.message
    if m.pick is not None:
        p = m.pick
        text = (f"{p.object_id} {p.model_id}: {p.result} {p.reason} (e {p.e_mm:.1f} mm, pattern {p.pattern}, "
                f"phi_s {p.phi_s_rad:.2f})")
    if m.kind != "phase" or not m.ok:
        level = rr.TextLogLevel.INFO if m.ok else rr.TextLogLevel.WARN
        rec.log("logs/cell", rr.TextLog(f"[cycle {m.cycle}] {m.kind}: {text}", level=level))
