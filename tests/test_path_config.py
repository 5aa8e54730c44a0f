"""The path config: defaults, JSON files with joint or TCP-pose sub-targets, refusals at load time."""

from __future__ import annotations

import json

import pytest

from common.errors import ConfigError
from common.service_main import load_config
from services.path.config import PathConfig


def test_defaults_have_sub_targets_above_the_workspace_and_the_dropoff_place():
    cfg = PathConfig()
    assert len(cfg.sub_targets) >= 3
    assert all(st.T_base_tcp.position_m[2] >= 0.45 for st in cfg.sub_targets)
    assert cfg.dropoff is not None and cfg.T_base_place.position_m[:2] == pytest.approx(cfg.dropoff.center_xy_m)


def test_a_json_file_gives_joint_and_pose_sub_targets(tmp_path):
    f = tmp_path / "path.json"
    f.write_text(json.dumps({"sub_targets": [
        {"name": "high", "q_rad": [0.0, -1.57, 1.2, -1.2, -1.57, 0.0]},
        {"name": "left", "T_base_tcp": {"position_m": [0.3, 0.3, 0.5], "quat_wxyz": [0, 0.7071068, 0.7071068, 0]}},
    ], "velocity_scale": 0.3}))
    cfg = load_config(PathConfig, str(f))
    assert [s.name for s in cfg.sub_targets] == ["high", "left"] and cfg.velocity_scale == 0.3


@pytest.mark.parametrize("bad", [
    {"sub_targets": [{"name": "x", "q_rad": [0, 0, 4.0, 0, 0, 0]}]},
    {"sub_targets": [{"name": "x"}]},
    {"velocity_scale": 0.0},
    {"q_wait_rad": [0, 0, 0, 0, 0, 7.0]},
])
def test_bad_configs_are_refused_with_the_reason(tmp_path, bad):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(ConfigError, match="not a valid PathConfig"):
        load_config(PathConfig, str(f))
