"""Scoring of detections against truth, as ../shared/bench/README.md defines it.

Translation error: centre distance [m]. Axis error: arccos(|z_est . z_true|). Pillar roll error: the angle
between x axes about z, modulo 90 deg. Greedy one-to-one matching, nearest centre first, same model only.
Found: 5 mm / 5 deg (pillar roll too); tight: 2 mm / 2 deg; false: no truth within 20 mm / 20 deg.
"""

from __future__ import annotations

import numpy as np

__all__ = ["axis_error_deg", "roll_error_deg", "score_scene"]


def axis_error_deg(Ta: np.ndarray, Tb: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(Ta[:3, 2] @ Tb[:3, 2]), 0, 1))))


def roll_error_deg(Ta: np.ndarray, Tb: np.ndarray, order: int = 4) -> float:
    """Roll about the (aligned) z axis, modulo 360/order [deg]."""
    za, xa = Ta[:3, 2], Ta[:3, 0]
    xb = Tb[:3, 0] - (Tb[:3, 0] @ za) * za  # the end-for-end flip keeps x, so no sign case
    a = np.degrees(np.arctan2(np.cross(xa, xb) @ za, xa @ xb))
    period = 360.0 / order
    a = (a + period / 2) % period - period / 2
    return float(abs(a))


def score_scene(dets: list[tuple[str, np.ndarray]], truth: list[tuple[str, np.ndarray]],
                shapes: dict[str, str]) -> dict:
    """Match detections (model id, T) to truths; returns per-truth errors and the false count."""
    pairs = sorted(((float(np.linalg.norm(d[1][:3, 3] - t[1][:3, 3])), i, j)
                    for i, d in enumerate(dets) for j, t in enumerate(truth) if d[0] == t[0]))
    used_d, used_t, match = set(), set(), {}
    for _dist, i, j in pairs:
        if i in used_d or j in used_t:
            continue
        used_d.add(i)
        used_t.add(j)
        match[j] = i
    per_truth = []
    for j, (mid, T) in enumerate(truth):
        if j not in match:
            per_truth.append({"model_id": mid, "found": False, "tight": False})
            continue
        D = dets[match[j]][1]
        te = float(np.linalg.norm(D[:3, 3] - T[:3, 3]) * 1000)
        ae = axis_error_deg(D, T)
        re = roll_error_deg(D, T) if shapes.get(mid) == "square_pillar" else 0.0
        per_truth.append({"model_id": mid, "t_mm": te, "axis_deg": ae, "roll_deg": re,
                          "found": te <= 5 and ae <= 5 and re <= 5, "tight": te <= 2 and ae <= 2 and re <= 2})
    false = 0
    for mid, D in dets:
        near = any(mid == t[0] and np.linalg.norm(D[:3, 3] - t[1][:3, 3]) <= 0.02
                   and axis_error_deg(D, t[1]) <= 20 for t in truth)
        false += int(not near)
    top = int(np.argmax([t[1][2, 3] for t in truth])) if truth else -1
    top_first = bool(dets) and top in match and match[top] == 0
    return {"truths": per_truth, "false": false, "top_first": top_first}
