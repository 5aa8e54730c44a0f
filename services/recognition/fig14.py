"""The paper's Fig. 14 classification (pure): each converged fit of the multi-start ICP against the truth, as
on the upper object (Fig. 14(a)), on a lower one (Fig. 14(b)) or a local minimum (Fig. 14(c)).

A fit is on an object when its centre lies within ``dist_m`` of the object's and its axis within ``angle_deg``
(up to the end-for-end flip): by default the shared bench's bound of a false detection (20 mm, 20 deg), so a
local minimum is what the bench would call a false detection. The upper object is the one whose centre is
highest. The paper counts the results on an object among those under the threshold (its 6 and 5 of 11) and
calls all the others local minima (its 25); we count both sides of the threshold, so a local minimum under it
(a false result the threshold lets through) and an on-object fit over it are visible.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from services.recognition.score import axis_error_deg

__all__ = ["Fig14Counts", "Placed", "fig14_counts", "place"]


class Placed(NamedTuple):
    """Where a pose landed: ``role`` "upper", "lower" or "local_minimum"; the nearest truth object's name and
    the errors against it (centre [mm], axis [deg]) whether or not it is on it."""

    role: str
    truth: str
    t_mm: float
    axis_deg: float


class Fig14Counts(NamedTuple):
    """Fig. 14's counts over one recognition's fits, with the lowest e of each class [mm] (nan: none) and the
    index of that fit in the list given (-1: none), the examples a figure shows."""

    converged: int
    under_threshold: int
    on_upper: int  # under the threshold, on the upper object (the paper's 6)
    on_lower: int  # under the threshold, on a lower object (the paper's 5)
    local_minima: int  # converged, on no object (the paper's 25: all but its 6 + 5)
    local_minima_under_threshold: int  # of those, under the threshold: false results it lets through
    on_object_over_threshold: int  # converged on an object but with e over the threshold
    e_matched_upper_mm: float
    e_matched_lower_mm: float
    e_unmatched_mm: float
    example_upper: int
    example_lower: int
    example_unmatched: int


def place(T: np.ndarray, truth: dict[str, np.ndarray], dist_m: float = 0.02, angle_deg: float = 20.0) -> Placed:
    """Classify the pose ``T`` (4x4, base) against ``truth`` (name -> T_base_object of every object in the
    scene at the scan, at least one)."""
    names = list(truth)
    d = [float(np.linalg.norm(T[:3, 3] - truth[n][:3, 3])) for n in names]
    near = names[int(np.argmin(d))]
    t_mm, axis = min(d) * 1000, axis_error_deg(T, truth[near])
    upper = max(names, key=lambda n: truth[n][2, 3])
    if t_mm > dist_m * 1000 or axis > angle_deg:
        return Placed("local_minimum", near, t_mm, axis)
    return Placed("upper" if near == upper else "lower", near, t_mm, axis)


def _best(e: np.ndarray, mask: np.ndarray) -> tuple[float, int]:
    if not mask.any():
        return float("nan"), -1
    i = int(np.flatnonzero(mask)[np.argmin(e[mask])])
    return float(e[i]), i


def fig14_counts(fits: list, truth: dict[str, np.ndarray], e_threshold_mm: float = 10.0, dist_m: float = 0.02,
                 angle_deg: float = 20.0) -> tuple[Fig14Counts, list[Placed | None]]:
    """The counts over ``fits`` (``common.messages.recognition.Fit``: pose, e, converged) and where each fit
    landed (None: did not converge)."""
    placed = [place(f.T_base_object.to_matrix(), truth, dist_m, angle_deg) if f.converged else None for f in fits]
    conv = np.array([p is not None for p in placed], bool)
    e = np.array([f.e_mm for f in fits], float)
    under = conv & (e < e_threshold_mm)
    role = np.array([p.role if p else "" for p in placed])
    up, low, miss = conv & (role == "upper"), conv & (role == "lower"), conv & (role == "local_minimum")
    (eu, iu), (el, il), (em, im) = _best(e, up), _best(e, low), _best(e, miss)
    counts = Fig14Counts(
        converged=int(conv.sum()), under_threshold=int(under.sum()), on_upper=int((up & under).sum()),
        on_lower=int((low & under).sum()), local_minima=int(miss.sum()),
        local_minima_under_threshold=int((miss & under).sum()),
        on_object_over_threshold=int(((up | low) & ~under).sum()),
        e_matched_upper_mm=eu, e_matched_lower_mm=el, e_unmatched_mm=em,
        example_upper=iu, example_lower=il, example_unmatched=im)
    return counts, placed
