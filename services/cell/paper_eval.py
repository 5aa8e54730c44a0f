"""The paper's experiment evaluated (pure): the figures of ``binpick paper`` from a session's replies and the
truth the hardware reported, beside the paper's own (``common.paper_data``). Nothing here runs inside the cell
loop, which never reads the truth.

Poses are given as the paper gives them: in its frame (our base frame with z shifted by
``paper_table_z_m``) and, because a cylinder's pose is only defined up to its symmetry (a roll about its axis
and the end-for-end flip), in the representative nearest the paper's pose of the same target, so that the
angles compare. Each cycle's re-recognition chooses its target as the cell does (upper first, then nearest).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from common.messages.cell import RunReply
from common.messages.recognition import RecognizeReply
from common.paper_data import FIG14, SETUP, TABLE1, TABLE2, TARGETS, PaperPose, paper_table_z_m
from common.se3 import rot_x, rot_y, rot_z, rpy_deg_from_matrix
from services.cell.choose import order_targets
from services.recognition.fig14 import fig14_counts, place
from services.recognition.score import axis_error_deg
from sim.scene import PAPER_EXPERIMENT_NAMES

__all__ = ["METHODS", "Cycle", "evaluate", "jsonable", "paper_pose", "paper_rotation"]

METHODS = {
    "paper": "the paper's: random starts, point-to-point ICP on the model points facing a view (Eq. 2), e by "
             "Eq. 1, the 10 mm threshold",
    "seeded": "the paper's ICP, Eqs. 1-2 and threshold, started from the improved method's axis seeds",
    "improved": "ours: axis seeds, point-to-plane fits, free-space verification, selection, joint refit",
}
KEYS = tuple(TARGETS)  # first, second, third: the order the paper picked them in


class Cycle(NamedTuple):
    """One scan of the session: the objects in the scene then (name -> T_base_object, picked ones gone) and
    each method's recognition of it."""

    truth: dict[str, np.ndarray]
    replies: dict[str, RecognizeReply]


def paper_rotation(p: PaperPose) -> np.ndarray:
    """The paper's angles as a rotation (R = Rz Ry Rx, ``common.paper_data``)."""
    return rot_z(math.radians(p.th_z_deg)) @ rot_y(math.radians(p.th_y_deg)) @ rot_x(math.radians(p.th_x_deg))


def _nearest_representative(R: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """The rotation R F Rz(phi) (F: identity or the flip Rx(pi)) nearest ``R_ref``: trace(R_ref^T R F Rz(phi))
    = (M00 + M11) cos phi + (M01 - M10) sin phi + M22 is largest at phi = atan2(M01 - M10, M00 + M11)."""
    best, score = R, -np.inf
    for F in (np.eye(3), rot_x(math.pi)):
        M = R_ref.T @ R @ F
        phi = math.atan2(M[0, 1] - M[1, 0], M[0, 0] + M[1, 1])
        cand = R @ F @ rot_z(phi)
        s = float(np.trace(R_ref.T @ cand))
        if s > score:
            best, score = cand, s
    return best


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _angles_like(R: np.ndarray, like: PaperPose) -> np.ndarray:
    """R's angles [deg] as the triple nearest the paper's: every rotation has two, (a, b, c) with |b| <= 90
    and (a + 180, 180 - b, c + 180); the paper's tables use both (Table 1's theta_y is -108)."""
    a = rpy_deg_from_matrix(R)
    ref = np.array([like.th_x_deg, like.th_y_deg, like.th_z_deg])
    cands = [_wrap(a), _wrap(np.array([a[0] + 180.0, 180.0 - a[1], a[2] + 180.0]))]
    return min(cands, key=lambda c: float(np.abs(_wrap(c - ref)).sum()))


def paper_pose(T: np.ndarray, like: PaperPose, radius_m: float) -> dict:
    """x, y, z [mm] in the paper's frame and the angles [deg] of the representative nearest ``like``, as the
    triple nearest its angles."""
    R = _nearest_representative(T[:3, :3], paper_rotation(like))
    a = _angles_like(R, like)
    return {"x_mm": T[0, 3] * 1e3, "y_mm": T[1, 3] * 1e3, "z_mm": (T[2, 3] + paper_table_z_m(radius_m)) * 1e3,
            "th_x_deg": a[0], "th_y_deg": a[1], "th_z_deg": a[2]}


def _paper_T(p: PaperPose, radius_m: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = paper_rotation(p)
    T[:3, 3] = (p.x_mm / 1e3, p.y_mm / 1e3, p.z_mm / 1e3 - paper_table_z_m(radius_m))
    return T


def _fig14(rep: RecognizeReply, truth: dict[str, np.ndarray], threshold_mm: float) -> dict:
    out = {"tried": rep.counts.tried}
    if rep.fits:
        c, _ = fig14_counts(rep.fits, truth, threshold_mm)
        return {**out, "counted": "every start's fit", **c._asdict()}
    # the improved method reports its hypothesis counts but not its fits: its detections are its results
    placed = [place(d.T_base_object.to_matrix(), truth) for d in rep.detections]
    e = [d.e_mm for d in rep.detections]
    role = [p.role for p in placed]

    def low(r: str) -> float:
        return min((x for x, q in zip(e, role, strict=True) if q == r), default=float("nan"))

    under = [x < threshold_mm for x in e]
    return {**out, "counted": "its detections (its fits are not reported)", "converged": len(placed),
            "under_threshold": sum(under), "fits_converged": rep.counts.converged,
            "fits_under_threshold": rep.counts.under_threshold,
            "on_upper": sum(r == "upper" and u for r, u in zip(role, under, strict=True)),
            "on_lower": sum(r == "lower" and u for r, u in zip(role, under, strict=True)),
            "local_minima": role.count("local_minimum"),
            "local_minima_under_threshold": sum(r == "local_minimum" and u for r, u in zip(role, under, strict=True)),
            "on_object_over_threshold": sum(r != "local_minimum" and not u for r, u in zip(role, under, strict=True)),
            "e_matched_upper_mm": low("upper"), "e_matched_lower_mm": low("lower"),
            "e_unmatched_mm": low("local_minimum")}


def _target(key: str, k: int, cyc: Cycle, method: str, radius_m: float, policy: str, tol_m: float) -> dict:
    rep = cyc.replies[method]
    row = {"target": key, "cycle": k + 1, "found": False, "detections": len(rep.detections),
           "points_used": rep.n_points_used}
    if not rep.detections:
        return row
    d = rep.detections[order_targets(rep.detections, policy, tol_m)[0]]
    T = d.T_base_object.to_matrix()
    p = place(T, cyc.truth)
    return {**row, "found": True, **paper_pose(T, TARGETS[key], radius_m), "e_mm": d.e_mm, "object": p.truth,
            "as_paper": p.truth == PAPER_EXPERIMENT_NAMES[key], "role": p.role, "t_err_mm": p.t_mm,
            "axis_err_deg": p.axis_deg}


def _truth_rows(cycles: list[Cycle], radius_m: float) -> list[dict]:
    """The settled objects as the paper's targets, and how far physics left them from the published poses."""
    rows = []
    for key, name in PAPER_EXPERIMENT_NAMES.items():
        T = cycles[0].truth[name]
        P = _paper_T(TARGETS[key], radius_m)
        rows.append({"target": key, "object": name, **paper_pose(T, TARGETS[key], radius_m),
                     "from_paper_mm": float(np.linalg.norm(T[:3, 3] - P[:3, 3]) * 1e3),
                     "from_paper_axis_deg": axis_error_deg(T, P)})
    return rows


def _picks(run: RunReply, cycles: list[Cycle]) -> list[dict]:
    out = []
    for p in run.picks:
        truth = cycles[p.cycle - 1].truth if p.cycle <= len(cycles) else {}
        obj = p.held or ""
        if not obj and truth:  # nothing held: the object the detection lies on, if it lies on one
            where = place(p.T_base_object.to_matrix(), truth)
            obj = "" if where.role == "local_minimum" else where.truth
        out.append({"cycle": p.cycle, "attempt": p.attempt, "object": obj,
                    "target": next((k for k, v in PAPER_EXPERIMENT_NAMES.items() if v == obj), ""),
                    "pattern": p.pattern, "phi_s_rad": p.phi_s_rad, "planner": p.planner, "e_mm": p.e_mm,
                    "result": p.result, "reason": p.reason, "contacts": list(p.contacts)})
    return out


def evaluate(cycles: list[Cycle], run: RunReply, methods: list[str], noise_mm: float, seed: int,
             points_in: int, picking: str, radius_m: float = 0.03, policy: str = "upper_then_nearest",
             upper_tolerance_m: float = 0.02) -> dict:
    """The paper's figures and ours, side by side (JSON-able; NaN where a class is empty). ``cycles[0]`` is
    the first scan (Fig. 14, Table 1); cycles 2 and 3 are the re-recognitions of Table 2; ``picking`` names
    the method the cell picked with."""
    ours = {}
    for m in methods:
        ours[m] = {"about": METHODS[m], "fig14": _fig14(cycles[0].replies[m], cycles[0].truth, SETUP.e_threshold_mm),
                   "targets": [_target(key, k, cycles[k], m, radius_m, policy, upper_tolerance_m)
                               for k, key in enumerate(KEYS) if k < len(cycles) and m in cycles[k].replies]}
    return {
        "paper": {"setup": SETUP._asdict(), "fig14": FIG14._asdict(),
                  "table1": {k: p._asdict() for k, p in TABLE1.items()},
                  "table2": {k: p._asdict() for k, p in TABLE2.items()}},
        "setup": {"noise_mm": noise_mm, "noise_reading": f"the LRF's +-{SETUP.lrf_precision_mm:g} mm read as "
                  "3 sigma" if abs(noise_mm - SETUP.lrf_precision_mm / 3) < 1e-9 else "as given (--noise-mm)",
                  "seed": seed, "paper_table_z_mm": paper_table_z_m(radius_m) * 1e3,
                  "points_in": points_in, "points_used": cycles[0].replies[methods[0]].n_points_used,
                  "truth": _truth_rows(cycles, radius_m), "picking_method": picking},
        "ours": ours,
        "picks": _picks(run, cycles),
        "picked": run.picked, "objects": run.objects_in_scene, "attempts": run.attempts,
        "contacts_non_target": run.contacts_non_target, "stop_reason": run.stop_reason, "session_s": run.wall_s,
    }


def jsonable(x, digits: int = 3):
    """``x`` with floats rounded to ``digits`` and NaN or infinite ones as None (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v, digits) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v, digits) for v in x]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return round(float(x), digits) if math.isfinite(x) else None
    return x
