"""Fig. 14's classification of multi-start fits against the truth: upper, lower, local minima, both sides of
the threshold, and the lowest-e example of each class."""

from __future__ import annotations

import math

import numpy as np

from common.messages.base import Pose
from common.messages.recognition import Fit
from common.se3 import make_T, rot_x, rot_y, rot_z
from services.recognition.fig14 import fig14_counts, place

LYING_X = rot_y(math.pi / 2)
TRUTH = {"top": make_T(rot_z(math.pi / 2) @ LYING_X, np.array([0.54, 0.0, 0.09])),
         "left": make_T(LYING_X, np.array([0.54, 0.06, 0.03])),
         "right": make_T(LYING_X, np.array([0.54, -0.06, 0.03]))}


def _fit(T, e_mm, converged=True, threshold=10.0):
    return Fit(model_id="cyl", T_base_object=Pose.from_matrix(T), e_mm=e_mm, n_model_points=100,
               converged=converged, under_threshold=converged and e_mm < threshold)


def _moved(name, dx=0.0, tilt_deg=0.0, flip=False):
    T = TRUTH[name].copy()
    T[0, 3] += dx
    T[:3, :3] = T[:3, :3] @ rot_x(math.radians(tilt_deg)) @ (rot_x(math.pi) if flip else np.eye(3))
    return T


def test_place_by_centre_and_axis_up_to_the_flip():
    assert place(_moved("top", 0.005, 3, flip=True), TRUTH).role == "upper"
    p = place(_moved("left", 0.01), TRUTH)
    assert p.role == "lower" and p.truth == "left" and abs(p.t_mm - 10) < 1e-6 and p.axis_deg < 1e-6
    assert place(_moved("right", 0.03), TRUTH).role == "local_minimum"  # centre 30 mm off
    tilted = place(_moved("right", 0.0, 30), TRUTH)
    assert tilted.role == "local_minimum" and tilted.truth == "right" and abs(tilted.axis_deg - 30) < 1e-6


def test_counts_both_sides_of_the_threshold_and_the_examples():
    fits = [_fit(_moved("top", 0.002), 7.2), _fit(_moved("top", 0.004), 8.0), _fit(_moved("left"), 9.6),
            _fit(_moved("right", 0.005), 11.0),  # on an object, over the threshold
            _fit(_moved("right", 0.05), 12.3), _fit(_moved("left", 0.0, 45), 6.1),  # local minima
            _fit(_moved("top", 0.3), 3.0, converged=False)]  # did not converge: not counted
    c, placed = fig14_counts(fits, TRUTH)
    assert (c.converged, c.under_threshold, c.on_upper, c.on_lower) == (6, 4, 2, 1)
    assert (c.local_minima, c.local_minima_under_threshold, c.on_object_over_threshold) == (2, 1, 1)
    assert (c.e_matched_upper_mm, c.e_matched_lower_mm, c.e_unmatched_mm) == (7.2, 9.6, 6.1)
    assert (c.example_upper, c.example_lower, c.example_unmatched) == (0, 2, 5)
    assert placed[-1] is None and placed[3].role == "lower"


def test_no_fits_of_a_class_give_nan_and_no_example():
    c, _ = fig14_counts([_fit(_moved("top"), 2.0)], TRUTH)
    assert c.on_upper == 1 and math.isnan(c.e_matched_lower_mm) and c.example_lower == -1
    assert c.example_unmatched == -1
