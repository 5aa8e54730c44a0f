"""The default layout of a binpick recording in Rerun."""

from __future__ import annotations

import rerun.blueprint as rrb

__all__ = ["blueprint"]


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="cell", origin="world",
                # the ground truth is there to compare with, off until toggled on in the blueprint panel
                overrides={"world/truth": rrb.EntityBehavior(visible=False)},
                eye_controls=rrb.EyeControls3D(position=(1.25, -0.95, 0.85), look_target=(0.42, 0.0, 0.1),
                                               eye_up=(0.0, 0.0, 1.0)),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="phase timings [ms]", origin="timings"),
                rrb.TimeSeriesView(name="services alive, gripper opening [mm]", origin="status"),
                rrb.TextLogView(name="events and logs", origin="logs"),
                row_shares=[3, 2, 3],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )
