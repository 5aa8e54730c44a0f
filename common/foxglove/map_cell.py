"""Mappings of the cell's events to foxglove.Log: targets, picks, failed phases (phase timings stay on the
binpick.CellEvent channel, for a plot of ``duration_s``)."""

from __future__ import annotations

from foxglove.messages import LogLevel

from common.foxglove.map_infra import log
from common.foxglove.mapping import FoxContext, fox_mapper
from common.messages.cell import CellEvent


@fox_mapper("binpick.CellEvent")
def cell_event(m: CellEvent, ctx: FoxContext):
    if m.kind == "phase" and m.ok:
        return []
    text = m.message
    if m.pick is not None:
        p = m.pick
        text = (f"{p.object_id} {p.model_id}: {p.result} {p.reason} (e {p.e_mm:.1f} mm, pattern {p.pattern}, "
                f"phi_s {p.phi_s_rad:.2f})")
    return [log(ctx, "cell", f"[cycle {m.cycle}] {m.kind}: {text}", LogLevel.Info if m.ok else LogLevel.Warning,
                m.kind)]
