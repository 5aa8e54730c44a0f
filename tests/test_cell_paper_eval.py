"""The paper experiment's figures (pure): poses in the paper's frame and angles, Fig. 14 per method, the
targets of each re-recognition, the picks, strict JSON, and the text report beside the published figures."""

from __future__ import annotations

import json
import math

import numpy as np

from common.messages.base import Pose
from common.messages.cell import PickRecord, RunReply
from common.messages.recognition import Detection, Fit, HypothesisCounts, RecognizeReply
from common.paper_data import TARGETS, paper_table_z_m
from common.se3 import rot_x, rot_z
from services.cell.paper_eval import Cycle, evaluate, jsonable, paper_pose, paper_rotation
from services.cell.paper_tables import render_paper
from sim.scene import CYLINDER, PAPER_EXPERIMENT_NAMES, paper_experiment_scene

TRUTH = {o.name: o.T_base_object.to_matrix() for o in paper_experiment_scene().objects}


def _shifted(name: str, dx: float = 0.0) -> np.ndarray:
    T = TRUTH[name].copy()
    T[0, 3] += dx
    return T


def _det(T: np.ndarray, e: float) -> Detection:
    return Detection(model_id=CYLINDER, T_base_object=Pose.from_matrix(T), e_mm=e, n_model_points=100,
                     inlier_fraction=1.0, n_explained=100, see_through=0.0)


def _fit(T: np.ndarray, e: float, converged: bool = True) -> Fit:
    return Fit(model_id=CYLINDER, T_base_object=Pose.from_matrix(T), e_mm=e, n_model_points=100,
               converged=converged, under_threshold=converged and e < 10)


def _reply(dets, fits=(), tried=48) -> RecognizeReply:
    return RecognizeReply(detections=list(dets), fits=list(fits), n_points_used=9000,
                          counts=HypothesisCounts(tried=tried, converged=sum(f.converged for f in fits),
                                                  under_threshold=sum(f.under_threshold for f in fits)))


def test_a_cylinder_pose_reads_as_the_published_angles_whatever_its_roll_and_flip():
    for key, p in TARGETS.items():
        T = np.eye(4)
        T[:3, :3] = paper_rotation(p) @ rot_z(1.3) @ rot_x(math.pi)  # same axis, another representative
        T[:3, 3] = (p.x_mm / 1e3, p.y_mm / 1e3, p.z_mm / 1e3 - paper_table_z_m(0.03))
        got = paper_pose(T, p, 0.03)
        assert np.allclose([got["x_mm"], got["y_mm"], got["z_mm"]], p[:3], atol=1e-9), key
        assert np.allclose([got["th_x_deg"], got["th_y_deg"], got["th_z_deg"]], p[3:6], atol=1e-6), key


def _session():
    top, left, right = (PAPER_EXPERIMENT_NAMES[k] for k in ("first", "second", "third"))
    fits = [_fit(_shifted(top, 0.002), 7.0), _fit(_shifted(left), 9.0), _fit(_shifted(right, 0.1), 12.0),
            _fit(_shifted(top, 0.3), 5.0, converged=False)]
    first = {"paper": _reply([_det(_shifted(top, 0.002), 7.0), _det(_shifted(left), 9.0)], fits),
             "improved": _reply([_det(TRUTH[n], 2.0) for n in (top, left, right)], tried=9)}
    second = {"paper": _reply([_det(_shifted(right), 3.0), _det(_shifted(left, 0.001), 3.5)]),
              "improved": _reply([_det(TRUTH[right], 2.1), _det(TRUTH[left], 2.2)])}
    third = {"paper": _reply([]), "improved": _reply([_det(TRUTH[right], 2.3)])}
    cycles = [Cycle(dict(TRUTH), first), Cycle({n: TRUTH[n] for n in (left, right)}, second),
              Cycle({right: TRUTH[right]}, third)]
    picks = [PickRecord(cycle=k + 1, attempt=1, object_id="obj0", model_id=CYLINDER,
                        T_base_object=Pose.from_matrix(TRUTH[n]), xyz_mm=(0, 0, 0), rpy_deg=(0, 0, 0), e_mm=2.0,
                        pattern="roll", phi_s_rad=2.0, result="picked", held=n)
             for k, n in enumerate((top, left, right))]
    run = RunReply(picks=picks, picked=3, attempts=3, cycles=4, objects_in_scene=3, stop_reason="cleared")
    return evaluate(cycles, run, ["paper", "improved"], 10 / 3, 0, 66000, "improved")


def test_evaluate_sets_each_method_beside_the_published_figures():
    f = _session()
    assert f["paper"]["fig14"]["e_matched_upper_mm"] == 7.2
    assert f["paper"]["table2"]["second"]["e_mm"] == 8.3 and f["paper"]["table2"]["third"]["e_mm"] == 7.8
    fig = f["ours"]["paper"]["fig14"]
    assert (fig["converged"], fig["under_threshold"], fig["on_upper"], fig["on_lower"], fig["local_minima"]) == \
        (3, 2, 1, 1, 1)
    assert fig["e_unmatched_mm"] == 12.0 and fig["counted"] == "every start's fit"
    imp = f["ours"]["improved"]["fig14"]
    assert (imp["converged"], imp["under_threshold"], imp["on_upper"], imp["on_lower"], imp["local_minima"]) == \
        (3, 3, 1, 2, 0)
    # each re-recognition's target as the cell chooses it: upper first, then nearest the robot
    rows = {r["target"]: r for r in f["ours"]["paper"]["targets"]}
    assert rows["first"]["object"] == "cyl_top" and abs(rows["first"]["t_err_mm"] - 2.0) < 1e-6
    assert rows["second"]["object"] == "cyl_left" and rows["second"]["as_paper"]
    assert not rows["third"]["found"]
    assert [p["target"] for p in f["picks"]] == ["first", "second", "third"] and f["picked"] == 3
    assert all(t["from_paper_mm"] < 15 for t in f["setup"]["truth"])


def test_the_figures_are_strict_json_and_the_report_quotes_the_paper():
    out = jsonable(_session())
    text = json.dumps(out, allow_nan=False)
    assert '"e_matched_upper_mm": 7.2' in text and "8.3" in text and "7.8" in text
    report = render_paper(out)
    for needle in ("published", "Fig. 14", "Tables 1-2", "picked 3 of 3 (published: 3 of 3)", "  7.2", "  8.3",
                   "  7.8", "nothing found in cycle 3"):
        assert needle in report, needle


def test_a_pick_on_no_object_names_none():
    far = _shifted("cyl_left", 0.15)
    miss = PickRecord(cycle=1, attempt=1, object_id="obj3", model_id=CYLINDER, T_base_object=Pose.from_matrix(far),
                      xyz_mm=(0, 0, 0), rpy_deg=(0, 0, 0), e_mm=9.5, result="no_grasp", reason="table")
    near = miss.model_copy(update={"T_base_object": Pose.from_matrix(_shifted("cyl_left", 0.005)), "result": "no_path"})
    cyc = Cycle(dict(TRUTH), {"improved": _reply([_det(TRUTH["cyl_top"], 2.0)])})
    f = evaluate([cyc], RunReply(picks=[miss, near], objects_in_scene=3), ["improved"], 10 / 3, 0, 1, "improved")
    assert [(p["object"], p["target"]) for p in f["picks"]] == [("", ""), ("cyl_left", "second")]
