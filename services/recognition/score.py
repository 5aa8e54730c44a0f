"""Scoring of detections against truth.

The primitives, as the shared bench's README defines it: translation error, the centre distance [m]; axis
error arccos(|z_est . z_true|); pillar roll error, the angle between x axes about z, modulo 90 deg. Greedy
one-to-one matching, nearest centre first, same model only. Found: 5 mm / 5 deg (pillar roll too); tight:
2 mm / 2 deg; false: no truth within 20 mm / 20 deg.

Any other part (a user's mesh), as the BOP benchmark does (Hodan et al. 2020): MSSD, the maximum distance
between the model's surface points under the two poses, minimised over the part's symmetries (an equivalent
pose is no error); found: MSSD <= 10 % of the part's diameter; tight: <= 5 %; false: no truth within 20 %.
Also reported: ADD-S [mm] (mean distance to the nearest surface point), the centre distance and the rotation
error modulo the symmetries.
"""

from __future__ import annotations

import numpy as np

__all__ = ["axis_error_deg", "mesh_errors", "roll_error_deg", "score_scene", "symmetry_rotations"]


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


def symmetry_rotations(sym, continuous_steps: int = 72) -> np.ndarray:
    """(K, 3, 3): the rotations (model frame) mapping a part with symmetry ``sym`` onto itself; a continuous
    symmetry about z sampled every 360 / ``continuous_steps`` deg."""
    n = continuous_steps if sym.continuous_z else max(1, int(sym.z_order))
    a = 2 * np.pi * np.arange(n) / n
    c, s = np.cos(a), np.sin(a)
    Rz = np.zeros((n, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    return np.concatenate([Rz, Rz @ np.diag([1.0, -1.0, -1.0])]) if sym.flip else Rz


def mesh_errors(model, D: np.ndarray, T: np.ndarray, spacing_m: float = 0.004) -> dict:
    """A detection ``D`` against the truth ``T`` of a part: MSSD and ADD-S [mm], the centre distance [mm] and
    the rotation error [deg], MSSD and rotation taken over the part's symmetries."""
    from services.recognition.nn import Index

    p, _ = model.sample_surface(spacing_m, 0)
    p = np.asarray(p, dtype=float)
    true_pts = p @ T[:3, :3].T + T[:3, 3]
    mssd, rot = np.inf, np.inf
    for S in symmetry_rotations(model.symmetry):
        R = D[:3, :3] @ S
        est = p @ R.T + D[:3, 3]
        mssd = min(mssd, float(np.linalg.norm(est - true_pts, axis=1).max()))
        rot = min(rot, float(np.degrees(np.arccos(np.clip((np.trace(R.T @ T[:3, :3]) - 1) / 2, -1, 1)))))
    adds = float(Index(p @ D[:3, :3].T + D[:3, 3]).nearest(true_pts)[1].mean())
    return {"mssd_mm": mssd * 1e3, "adds_mm": adds * 1e3, "t_mm": float(np.linalg.norm(D[:3, 3] - T[:3, 3]) * 1e3),
            "rot_deg": rot, "diameter_mm": 2e3 * float(model.bounding_radius_m)}


def score_scene(dets: list[tuple[str, np.ndarray]], truth: list[tuple[str, np.ndarray]],
                shapes: dict[str, str], models: dict | None = None) -> dict:
    """Match detections (model id, T) to truths; returns per-truth errors and the false count. ``models``:
    model id -> model, for the parts other than the primitives (scored by MSSD, see the module doc)."""
    if models and any(shapes.get(mid) not in ("cylinder", "square_pillar") for mid, _ in truth):
        return _score_meshes(dets, truth, shapes, models)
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


def _score_meshes(dets, truth, shapes: dict[str, str], models: dict) -> dict:
    """``score_scene`` with every part that is not a primitive scored by MSSD (greedy, least error first)."""
    err: dict[tuple[int, int], dict] = {}
    for i, (dm, D) in enumerate(dets):
        for j, (tm, T) in enumerate(truth):
            if dm != tm or np.linalg.norm(D[:3, 3] - T[:3, 3]) > 2 * models[tm].bounding_radius_m:
                continue
            if shapes.get(tm) in ("cylinder", "square_pillar"):
                te = float(np.linalg.norm(D[:3, 3] - T[:3, 3]) * 1000)
                ae = axis_error_deg(D, T)
                re = roll_error_deg(D, T) if shapes[tm] == "square_pillar" else 0.0
                err[i, j] = {"t_mm": te, "axis_deg": ae, "roll_deg": re, "found": te <= 5 and ae <= 5 and re <= 5,
                             "tight": te <= 2 and ae <= 2 and re <= 2, "near": te <= 20 and ae <= 20, "key": te}
            else:
                e = mesh_errors(models[tm], D, T)
                d = e["diameter_mm"]
                err[i, j] = {**e, "found": e["mssd_mm"] <= 0.1 * d, "tight": e["mssd_mm"] <= 0.05 * d,
                             "near": e["mssd_mm"] <= 0.2 * d, "key": e["mssd_mm"]}
    used_d, used_t, match = set(), set(), {}
    for (i, j), _e in sorted(err.items(), key=lambda kv: kv[1]["key"]):
        if i not in used_d and j not in used_t:
            used_d.add(i)
            used_t.add(j)
            match[j] = i
    per_truth = []
    for j, (mid, _) in enumerate(truth):
        if j not in match:
            per_truth.append({"model_id": mid, "found": False, "tight": False})
        else:
            e = {k: v for k, v in err[match[j], j].items() if k not in ("key", "near")}
            per_truth.append({"model_id": mid, **e})
    false = sum(not any(e["near"] for (i2, _), e in err.items() if i2 == i) for i in range(len(dets)))
    top = int(np.argmax([t[1][2, 3] for t in truth])) if truth else -1
    return {"truths": per_truth, "false": false, "top_first": bool(dets) and top in match and match[top] == 0}
