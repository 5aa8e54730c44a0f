"""plan_grasps on a mesh target (generated example parts, a synthetic cloud sampled from their surfaces): the
part's grasp set ranked as candidates ('antipodal'), rejections by reason (the table, a fitted neighbour, a
neighbour seen only in the cloud), and with a declared grasp axis the paper's five patterns as well."""

from __future__ import annotations

import numpy as np
import pytest
from grasp_parts import parts  # noqa: F401  (the session fixture)

from common.messages.grasp import PATTERN_NAMES, REJECTION_REASONS
from common.se3 import inv
from services.grasp.antipodal import grasp_set
from services.grasp.config import AntipodalConfig, GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import lying, on_table, request, sampled_cloud

CFG = GraspConfig(antipodal=AntipodalConfig(n_samples=500))  # a set sampled at first use: 500 points suffice


@pytest.fixture(scope="module")
def scene(parts):  # noqa: F811
    """The L-angle lying on the table, the bracket beside it (its surface 20-40 mm from the L's)."""
    models = {n: parts.spec(n) for n in ("l_angle", "bracket")}
    target = ("t", "l_angle", on_table(parts.get("l_angle"), lying(0.54, 0.0, 0.0, 0.3)))
    nb = ("nb", "bracket", on_table(parts.get("bracket"), lying(0.53, -0.085, 0.0, 0.3)))
    return models, target, nb, sampled_cloud([target, nb], models)


def _plan(req):
    rep = plan_grasps(req, CFG)
    assert sum(rep.rejected.values()) + len(rep.grasps) + rep.n_unchecked == rep.n_candidates
    assert set(rep.rejected) <= set(REJECTION_REASONS)
    return rep


def test_a_mesh_target_gets_ranked_grasps_of_its_grasp_set(parts, scene):  # noqa: F811
    models, target, nb, cloud = scene
    rep = _plan(request("t", [target, nb], cloud, models, exhaustive=True, max_grasps=10))
    assert rep.ok, rep.reason
    assert {g.pattern for g in rep.grasps} == {"antipodal"}
    own = grasp_set(parts.get("l_angle"), CFG.antipodal)  # the same files, sampled alike (deterministic)
    assert rep.n_candidates >= len(own)
    T_bo = target[2]
    sets = np.array([g.T_object_tcp for g in own])
    for g in rep.grasps:
        assert 0 < g.quality <= 1 and g.opening_m >= g.object_width_m + 2 * CFG.hand.min_clearance_m - 1e-9
        if g.backoff_m == 0:  # one of the set's grasps at the fitted pose, its width from the set
            k = int(np.argmin(np.abs(sets - inv(T_bo) @ g.T_base_hand.to_matrix()).reshape(len(sets), -1).max(1)))
            assert np.allclose(sets[k], inv(T_bo) @ g.T_base_hand.to_matrix(), atol=1e-6)
            assert abs(own[k].width_m - g.object_width_m) < 1e-9
    # closest first, a grasp of lower quality ranked as if farther; the shallow copies after the full-depth
    far = np.array([g.distance_m + (1 - g.quality) * CFG.reach.quality_weight_m for g in rep.grasps])
    shallow = np.isclose([g.backoff_m for g in rep.grasps], CFG.hand.shallow_backoff_m)
    assert not (np.diff(shallow.astype(int)) < 0).any()
    for part in (far[~shallow], far[shallow]):
        assert (np.diff(part) >= -CFG.reach.tie_m - 1e-9).all()
    # why the others were refused: the table under a lying part, the fitted neighbour by name
    assert rep.rejected.get("table", 0) > 0 and rep.rejected.get("hand_object", 0) > 0
    rows = rep.rejections.rows()
    assert {r.other for r in rows if r.reason == "hand_object"} == {"nb"}
    assert all(r.pattern == "antipodal" for r in rows)


def test_a_neighbour_seen_only_in_the_cloud_refuses_the_hand_by_its_points(scene):
    models, target, _, cloud = scene
    rep = _plan(request("t", [target], cloud, models, exhaustive=True))
    assert rep.ok, rep.reason
    hits = [r for r in rep.rejections.rows() if r.reason in ("hand_cloud", "approach") and r.count > 0]
    assert hits and all("cloud points" in r.detail for r in hits)


def test_a_declared_grasp_axis_adds_the_five_patterns_measured_on_the_mesh(parts, scene):  # noqa: F811
    models, target, _, _ = scene
    spec = dict(models["l_angle"], grasp_axis={"origin_m": [0, 0, 0], "direction": [0, 0, 1],
                                               "span_m": [-0.045, 0.045]})
    axis_models = {"l_axis": spec}
    objs = [("t", "l_axis", target[2])]
    rep = _plan(request("t", objs, sampled_cloud(objs, axis_models), axis_models, exhaustive=True))
    names = {g.pattern for g in rep.grasps} | {r.pattern for r in rep.rejections.rows()}
    assert names == set(PATTERN_NAMES)  # the five along the axis and the grasp set
    assert rep.ok
    # only the five: the grasp set left out on request
    five = list(PATTERN_NAMES[:5])
    rep5 = _plan(request("t", objs, sampled_cloud(objs, axis_models), axis_models, exhaustive=True, patterns=five))
    assert {r.pattern for r in rep5.rejections.rows()} | {g.pattern for g in rep5.grasps} <= set(five)
    assert rep5.rejected.get("no_grip", 0) + rep5.rejected.get("hand_target", 0) > 0  # measured on the L
