"""The cell's re-scan through a real simulated scanner (``Session.scan``): after a pick only the lines of the
up view over the picked part are swept; where a neighbour moved, every view sweeps its lines over it again, so
its sides are in the kept cloud as well as its top."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.base import Pose
from common.messages.cell import RunRequest
from common.messages.recognition import Detection
from common.messages.sim import ObjectSpec, ResetRequest
from services.cell.config import CellConfig
from services.cell.session import Session
from sim.config import SimConfig
from sim.core import SimCore
from sim.scene import random_pile_scene


class _SimCalls:
    """The session's calls answered by an in-process sim core (the scanner is real; no bus)."""

    def __init__(self, core: SimCore):
        self.core, self.waits = core, []

    def call(self, key: str, req, reply_type, timeout_s: float):
        assert key == "sim/scan"
        return self.core.scan(req)


def _det(core: SimCore, k: int) -> Detection:
    return Detection(model_id=core.world.object_models[k], T_base_object=Pose.from_matrix(core.world.object_poses()[k]),
                     e_mm=2.0, n_model_points=100, inlier_fraction=0.9, n_explained=200, see_through=0.0)


def _lying(x: float, y: float, yaw: float) -> Pose:
    """A cylinder lying on the table at (x, y), its axis at ``yaw`` [rad] from base x."""
    c, si = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]]) @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    T[:3, 3] = (x, y, 0.03)
    return Pose.from_matrix(T)


def _strip_direction() -> np.ndarray:
    """Along the up view's scan lines on the table (its middle line's plane, horizontally): parts placed along
    it lie under the same lines."""
    from common.kinematics import lrf_poses

    core = SimCore(SimConfig(scan_mode="placed"))
    q = core.scanner.sweep(core.world, "up", core.world.scene.lrf.lines_per_view).q_rad
    y = lrf_poses(q[len(q) // 2])[:3, 1]
    return y[:2] / np.linalg.norm(y[:2])


@pytest.fixture(scope="module")
def setup():
    u = _strip_direction()
    yaw = float(np.arctan2(-u[0], u[1]))  # the axes across the strip: the parts lie side by side along it
    a, b = np.array([0.54, 0.0]) - 0.035 * u, np.array([0.54, 0.0]) + 0.035 * u
    scene = random_pile_scene(1, 0).model_copy(update={"pile": None, "objects": (
        ObjectSpec(name="cyl_a", model_id="cylinder_r30_l150", T_base_object=_lying(*a, yaw)),
        ObjectSpec(name="cyl_b", model_id="cylinder_r30_l150", T_base_object=_lying(*b, yaw)))})
    core = SimCore(SimConfig(scan_mode="physics"))
    core.reset(ResetRequest(scene=scene))
    s = Session(None, CellConfig(rescan=True), RunRequest(scene=scene), lambda e: None)
    s.calls = _SimCalls(core)
    first, _ = s.scan()
    assert first.ok and first.changed_cells == -1 and set(s.solved) == {"front", "up", "left", "right"}
    return core, s, u
def _on(scan, model, T: np.ndarray, tol_m: float = 0.004) -> int:
    """How many of the view's points lie on the part's surface at pose T (within ``tol_m``)."""
    local = (np.asarray(scan.points, dtype=float) - T[:3, 3]) @ T[:3, :3]
    return int((np.abs(model.signed_distance(local)) < tol_m).sum())


def test_a_pick_re_scans_the_lines_over_it_and_a_moved_neighbour_with_every_view(setup):
    core, s, u = setup
    w = core.world
    k, j = w.object_index("cyl_a"), w.object_index("cyl_b")
    picked = _det(core, k)
    gone = np.eye(4)
    gone[:3, 3] = (0.0, 0.9, 0.05)
    w.set_object_pose(k, gone)  # picked: lifted out
    lines = s.rescan_lines([picked])
    assert lines is not None and 0 < lines[1] - lines[0] < 79  # a run of the up view's lines, not all
    t0 = w.data.time
    quiet, _ = s.scan([picked])
    assert quiet.ok and quiet.more_views == 0 and w.data.time - t0 < 3.0  # the picked part's strip only
    # its neighbour rolls 6 cm on, away from where the picked part lay (under the same lines)
    T = w.object_poses()[j]
    T[:2, 3] += 0.06 * u
    w.set_object_pose(j, T)
    moved, _ = s.scan([picked])
    assert moved.ok and moved.more_views >= 2  # a neighbour moved: the views swept again over it
    T = w.object_poses()[j]  # where it is now (the sweeps ran physics)
    model = core.catalogue.get(w.object_models[j])
    side = {v: _on(s.views[v], model, T) for v in ("front", "left", "right")}
    assert sum(side.values()) > 100, side  # its sides as they are now, not only the up view's top
