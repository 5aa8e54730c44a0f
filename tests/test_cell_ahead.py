"""Planning ahead (services.cell.ahead): a plan made ahead is used only where the pile did not change, and the
background work hands back its result or its error."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from common.messages.base import Pose
from common.messages.recognition import Detection
from services.cell.ahead import Background, near_change


def _det(x: float, y: float) -> Detection:
    return Detection(model_id="cylinder_r30_l150", T_base_object=Pose(position_m=(x, y, 0.03)), e_mm=2.0,
                     n_model_points=100, inlier_fraction=0.9, n_explained=200, see_through=0.0)


def test_a_change_near_the_target_voids_the_plan_and_one_far_away_does_not():
    cells = np.floor(np.array([[0.60, -0.10], [0.61, -0.10]]) / 0.02).astype(int)
    assert near_change(_det(0.62, -0.05), cells, 0.10)
    assert not near_change(_det(0.40, 0.12), cells, 0.10)
    assert not near_change(_det(0.60, -0.10), np.zeros((0, 2), int), 0.10)


def test_background_work_runs_beside_the_caller_and_hands_back_its_result_or_error():
    gate = threading.Event()
    bg = Background(lambda: (gate.wait(5.0), 42)[1])
    gate.set()  # the caller goes on while the work waits: it runs in its own thread
    assert bg.join() == 42 and bg.wall_s >= 0.0

    def fail():
        raise ValueError("no plan")

    with pytest.raises(ValueError, match="no plan"):
        Background(fail).join()
