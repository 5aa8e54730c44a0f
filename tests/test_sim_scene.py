"""Scene specs: the paper default, seeded random piles, JSON round trip, field-naming validation."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from common.errors import ConfigError
from common.messages.sim import SceneSpec
from common.parts import load_catalogue
from sim.scene import (
    CYLINDER,
    PILLAR,
    check_models,
    initial_objects,
    load_scene,
    paper_scene,
    random_pile_scene,
    write_random_scene,
)
from sim.world import build_world


def test_paper_scene_is_three_cylinders_one_across_two():
    s = paper_scene()
    assert [o.model_id for o in s.objects] == [CYLINDER] * 3
    T = {o.name: o.T_base_object.to_matrix() for o in s.objects}
    # the two lower ones are parallel, along x, on the table, apart by more than a finger (12 mm)
    assert abs(T["cyl_left"][:3, 2] @ T["cyl_right"][:3, 2]) > 0.999
    gap = abs(T["cyl_left"][1, 3] - T["cyl_right"][1, 3]) - 2 * 0.03
    assert gap > 0.03
    assert abs(T["cyl_top"][:3, 2] @ T["cyl_left"][:3, 2]) < 0.5  # across
    assert T["cyl_top"][2, 3] > 0.08
    assert all(abs(t[0, 3] - 0.54) < 0.01 for t in T.values())


def test_random_pile_is_seeded_and_mixed(tmp_path):
    a, b = random_pile_scene(10, 7), random_pile_scene(10, 7)
    assert a == b and a != random_pile_scene(10, 8)
    assert set(a.pile.counts) == {CYLINDER, PILLAR} and sum(a.pile.counts.values()) == 10
    cat = load_catalogue()
    pa = [o.T_base_object for o in initial_objects(a, cat)]
    pb = [o.T_base_object for o in initial_objects(b, cat)]
    assert all(np.array_equal(x, y) for x, y in zip(pa, pb, strict=True))
    path = tmp_path / "s.json"
    written = write_random_scene(10, 7, path)
    assert load_scene(path) == written == a


def test_pile_objects_start_apart():
    w = build_world(random_pile_scene(12, 3), load_catalogue())
    import mujoco

    mujoco.mj_forward(w.model, w.data)
    objs = set(w.object_names)
    pairs = {(w.geom_owner[g1], w.geom_owner[g2]) for g1, g2 in w.data.contact.geom[:w.data.ncon]}
    assert not [p for p in pairs if p[0] in objs and p[1] in objs]


def test_bad_spec_names_the_field(tmp_path):
    raw = paper_scene().model_dump(mode="json")
    raw["lrf"]["sigma_m"] = -1.0
    with pytest.raises(ValidationError) as e:
        SceneSpec.model_validate(raw)
    assert "lrf.sigma_m" in str(e.value).replace("\n", ".").replace(" ", "") or "sigma_m" in str(e.value)
    p = tmp_path / "bad.json"
    p.write_text('{"objects": []}')
    with pytest.raises(ConfigError, match="objects or a pile"):
        load_scene(p)


def test_unknown_model_is_named():
    raw = paper_scene().model_dump(mode="json")
    raw["objects"][1]["model_id"] = "teapot"
    reason = check_models(SceneSpec.model_validate(raw), load_catalogue())
    assert reason.startswith("scene.objects.1.model_id") and "teapot" in reason and CYLINDER in reason


def test_paper_experiment_scene_settles_at_the_published_poses():
    import math

    from common.messages.sim import ResetRequest
    from common.paper_data import TARGETS
    from sim.core import SimCore
    from sim.scene import PAPER_EXPERIMENT_NAMES, PAPER_NOISE_MM, paper_experiment_scene

    scene = paper_experiment_scene()
    assert abs(scene.lrf.sigma_m - PAPER_NOISE_MM / 1000) < 1e-12 and scene.bin is None
    reply = SimCore().reset(ResetRequest(scene=scene))
    assert reply.ok and reply.settled
    got = {o.name: o.T_base_object.to_matrix() for o in reply.objects}
    for key, name in PAPER_EXPERIMENT_NAMES.items():
        p, T = TARGETS[key], got[name]
        assert np.hypot(T[0, 3] * 1e3 - p.x_mm, T[1, 3] * 1e3 - p.y_mm) < 2.0, name
        assert abs(T[2, 2]) < 0.01, name  # lying
        rest = 0.09 if p.lying_on == "two cylinders" else 0.03
        assert abs(T[2, 3] - rest) < 0.002, name
        yaw = math.degrees(math.atan2(T[1, 2], T[0, 2]))
        want = math.degrees(math.atan2(*_paper_axis_yx(p)))
        assert abs((yaw - want + 90) % 180 - 90) < 1.0, name


def _paper_axis_yx(p) -> tuple[float, float]:
    import math

    from common.se3 import rot_x, rot_y, rot_z

    R = rot_z(math.radians(p.th_z_deg)) @ rot_y(math.radians(p.th_y_deg)) @ rot_x(math.radians(p.th_x_deg))
    return R[1, 2], R[0, 2]


def test_paper_experiment_scene_refuses_a_bad_noise():
    from sim.scene import paper_experiment_scene

    with pytest.raises(ConfigError, match="valid: 0 to 100 mm"):
        paper_experiment_scene(noise_mm=-1)


def test_paper_experiment_scene_density():
    from sim.scene import paper_experiment_scene

    assert paper_experiment_scene(lines_per_view=20).lrf.lines_per_view == 20
    with pytest.raises(ConfigError, match="valid: 1 to 2000"):
        paper_experiment_scene(lines_per_view=0)
