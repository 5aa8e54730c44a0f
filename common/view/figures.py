"""A figure as a Rerun recording: panels of a point cloud with fitted models, each panel at its own time, one
3-D view looking at the pile as the session's view does; ``common.view.snapshot`` saves each as a PNG (e.g.
the paper's Fig. 14: a fit on the upper object, one on a lower object, a local minimum)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from common.view.draw import clear_object, draw_object

__all__ = ["FigureObject", "Panel", "write_figure"]

_T0_NS = 10**18  # panel times: 1 s apart from here (a recording of its own, not on the session's clock)


class FigureObject(NamedTuple):
    """A catalogue model drawn at ``T`` (4x4, base frame [m]) with a label."""

    model_id: str
    T: np.ndarray
    label: str
    color: tuple[int, int, int] = (60, 200, 255)


class Panel(NamedTuple):
    """One picture: its name (the PNG's suffix), the cloud (N, 3) [m] and the models drawn on it."""

    name: str
    points: np.ndarray
    objects: tuple[FigureObject, ...]


def _blueprint(title: str) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Spatial3DView(name=title, origin="world",
                          eye_controls=rrb.EyeControls3D(position=(0.84, -0.34, 0.32), look_target=(0.54, 0.0, 0.04),
                                                         eye_up=(0.0, 0.0, 1.0))),
        rrb.TimePanel(state="collapsed"), collapse_panels=True)


def write_figure(path: str | Path, title: str, panels: list[Panel]) -> list[tuple[str, int]]:
    """Write the panels to the ``.rrd`` at ``path``; returns (name, stamp [ns]) of each panel, the moments to
    snapshot."""
    rec = rr.RecordingStream("binpick", recording_id=Path(path).stem)
    rec.save(str(path), default_blueprint=_blueprint(title))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    moments, shown, shown_at = [], 0, {}
    for i, p in enumerate(panels):
        stamp = _T0_NS + i * 10**9
        rec.set_time("time", timestamp=np.datetime64(stamp, "ns"))
        for k in range(len(p.objects), shown):  # the last panel's models this one does not redraw
            clear_object(rec, f"world/fits/{k}", shown_at)
        shown = len(p.objects)
        z = p.points[:, 2] if len(p.points) else np.zeros(0)
        shade = np.clip(80 + 2000 * z, 80, 255).astype(np.uint8)  # higher points lighter: the pile's layers
        rec.log("world/cloud", rr.Points3D(p.points, colors=np.stack([shade] * 3, axis=1), radii=0.0012))
        for k, o in enumerate(p.objects):
            draw_object(rec, f"world/fits/{k}", o.model_id, o.T, o.color, o.label, shown=shown_at)
        moments.append((p.name, stamp))
    rec.flush()
    rec.disconnect()
    return moments
