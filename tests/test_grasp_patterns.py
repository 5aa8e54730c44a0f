"""The hand frame from the grasp axis (Fig. 7) and the five search patterns (Fig. 8)."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.grasp import PATTERN_NAMES
from common.parts import Catalogue
from services.grasp.config import PatternConfig
from services.grasp.frames import axis_frame
from services.grasp.patterns import generate, hand_poses
from services.grasp.scenes import BENCH_MODELS, lying, standing

CAT = Catalogue.from_specs(BENCH_MODELS)
REF = np.array([0.45, 0.0, 0.50])


def _angle_to_axis(T: np.ndarray, d: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(np.abs(T[:, :3, 0] @ d), 0.0, 1.0))


@pytest.mark.parametrize("model_id", ["cylinder", "square_pillar"])
def test_each_pattern_yields_candidates_anchored_on_x_e_parallel_to_the_axis(model_id):
    model = CAT.get(model_id)
    frame = axis_frame(model, lying(0.54, 0.05, 0.03, 0.4), REF)
    c = generate(frame, PatternConfig())
    d = frame.direction
    assert np.isclose(abs(frame.R0[:, 0] @ d), 1.0)  # Fig. 7 (a)
    assert set(np.asarray(PATTERN_NAMES)[c.pattern]) == set(PatternConfig().enabled)  # no 'antipodal' here
    for name in PatternConfig().enabled:
        sel = c.pattern == PATTERN_NAMES.index(name)
        assert sel.sum() > 0, name
        dev = _angle_to_axis(c.T[sel], d)
        if name in ("horizontal", "roll"):
            assert np.allclose(dev, 0.0, atol=1e-9), name  # X_E stays parallel to the axis
        else:  # tilted / turned away from X_E || axis by exactly the pattern's angle
            assert np.allclose(dev, np.abs(c.angle[sel]), atol=1e-9), name
        # every pattern starts from the X_E || axis frame: at angle 0 it is parallel
        T0 = hand_poses(frame, c.pattern[sel], c.s[sel], np.zeros(sel.sum()), c.turn[sel], c.flip[sel])
        assert np.allclose(_angle_to_axis(T0, d), 0.0, atol=1e-9), name
    # TCPs lie on the axis, within its span
    rel = c.T[:, :3, 3] - frame.origin
    assert np.allclose(rel - np.outer(rel @ d, d), 0.0, atol=1e-12)
    assert np.all(np.abs(rel @ d) <= model.half_extents_m[2])
    # rotations are proper
    R = c.T[:, :3, :3]
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)


def test_fig7_approach_points_from_the_closest_circumference_point_to_the_axis():
    model = CAT.get("cylinder")
    T = lying(0.60, 0.0, 0.03)
    frame = axis_frame(model, T, REF)
    z_e = frame.R0[:, 2]
    c = frame.origin - REF
    c_perp = c - (c @ frame.direction) * frame.direction
    assert np.allclose(z_e, c_perp / np.linalg.norm(c_perp))  # Z_E = C, toward the axis
    assert z_e[2] < -0.9  # seen from above the pile: approached from above
    assert np.allclose(np.cross(frame.R0[:, 1], z_e), frame.R0[:, 0])  # right-handed, Y_E = Z_E x X_E


def test_square_pillar_grasps_across_either_pair_of_faces():
    model = CAT.get("square_pillar")
    T = standing(0.55, 0.0, 0.075, 0.3)
    frame = axis_frame(model, T, REF)
    assert frame.n_turns == 4
    c = generate(frame, PatternConfig())
    faces = T[:3, :2].T  # the face normals x, y of the model
    hz = c.pattern == PATTERN_NAMES.index("horizontal")
    roll = c.pattern == PATTERN_NAMES.index("roll")
    for sel in (hz, roll):
        y_e = c.T[sel][:, :3, 1]
        assert np.allclose(np.abs(y_e @ faces.T).max(axis=1), 1.0)  # fingers close across two faces
    closing = {int(np.argmax(np.abs(y @ faces.T))) for y in c.T[hz | roll][:, :3, 1]}
    assert closing == {0, 1}  # both pairs of faces
    assert set(c.turn[roll].tolist()) == {1, 2, 3}


def test_ranges_and_steps_are_configurable():
    model = CAT.get("cylinder")
    frame = axis_frame(model, lying(0.54, 0.0, 0.03), REF)
    few = generate(frame, PatternConfig(roll_max_rad=0.2, roll_step_rad=0.1, both_hand_directions=False,
                                        enabled=("horizontal", "roll")))
    assert set(few.pattern.tolist()) == {0, 2}
    assert np.allclose(np.unique(np.abs(few.angle[few.pattern == 2])), [0.1, 0.2])
    assert not few.flip.any()
