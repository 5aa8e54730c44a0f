"""The generated URDF (pinocchio), MJCF (MuJoCo) and the DH table agree; the description is consistent."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from common.kinematics import (
    InvalidJointsError,
    dh_flange_poses,
    lrf_poses,
    pin_model,
    tcp_pose,
    tcp_poses,
    validate_q,
)
from common.robot import (
    GRIPPER,
    JOINT_NAMES,
    Q_LOWER,
    Q_UPPER,
    Q_WAIT,
    T_FLANGE_LRF,
    T_FLANGE_TCP,
    TCP_DEPTH_M,
    lrf_ray_directions,
)
from common.robot_xml import robot_mjcf, robot_mjcf_parts, robot_urdf


@pytest.fixture(scope="module")
def configs():
    return np.random.default_rng(7).uniform(Q_LOWER, Q_UPPER, size=(1000, 6))


def test_urdf_mjcf_dh_agree_on_tcp(configs):
    model = pin.buildModelFromXML(robot_urdf())
    data = model.createData()
    fid = model.getFrameId("tcp")
    m = mujoco.MjModel.from_xml_string(robot_mjcf())
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    T_dh = tcp_poses(configs)
    worst_pin = worst_mj = 0.0
    for q, T in zip(configs, T_dh, strict=True):
        pin.framesForwardKinematics(model, data, q)
        worst_pin = max(worst_pin, float(np.abs(data.oMf[fid].homogeneous - T).max()))
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        T_mj = np.eye(4)
        T_mj[:3, :3] = d.site_xmat[sid].reshape(3, 3)
        T_mj[:3, 3] = d.site_xpos[sid]
        worst_mj = max(worst_mj, float(np.abs(T_mj - T).max()))
    assert worst_pin < 1e-9
    assert worst_mj < 1e-9


def test_tcp_and_lrf_poses_are_the_flange_pose_times_the_mount(configs):
    q = configs.reshape(10, 100, 6)
    F = dh_flange_poses(q)
    assert F.shape == (10, 100, 4, 4)
    assert np.abs(tcp_poses(q) - F @ T_FLANGE_TCP).max() < 1e-15
    assert np.abs(lrf_poses(q) - F @ T_FLANGE_LRF).max() < 1e-15
    assert tcp_poses(Q_WAIT).shape == (4, 4) and (tcp_poses(Q_WAIT)[3] == [0, 0, 0, 1]).all()


def test_lrf_site_matches_description():
    m = mujoco.MjModel.from_xml_string(robot_mjcf())
    d = mujoco.MjData(m)
    d.qpos[:6] = Q_WAIT
    mujoco.mj_kinematics(m, d)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "lrf")
    T = dh_flange_poses(Q_WAIT) @ T_FLANGE_LRF
    assert np.allclose(d.site_xpos[sid], T[:3, 3], atol=1e-12)
    dirs = lrf_ray_directions(5)
    assert np.allclose(dirs[2], [0, 0, 1]) and np.allclose(np.linalg.norm(dirs, axis=1), 1)


def test_model_structure():
    model = pin_model()
    assert model.nq == 6
    assert [model.names[i] for i in range(1, 7)] == list(JOINT_NAMES)
    assert np.allclose(model.upperPositionLimit, Q_UPPER)
    m = mujoco.MjModel.from_xml_string(robot_mjcf())
    assert m.nu == 7 and m.neq == 1 and m.njnt == 8
    rng = m.jnt_range[:6]
    assert np.allclose(rng[:, 1], Q_UPPER)  # radians, not degrees


def test_workspace_in_front_and_waiting_posture_looks_down():
    T0 = tcp_pose(np.zeros(6))
    assert T0[0, 3] > 0.7  # arm stretched along +x of base at q = 0
    Tw = tcp_pose(Q_WAIT)
    assert np.allclose(Tw[:3, 2], [0, 0, -1], atol=1e-3)
    assert np.allclose(Tw[:3, 3], [0.45, 0.0, 0.5], atol=2e-3)


def test_gripper_reaches_past_axis_of_60mm_cylinder():
    assert TCP_DEPTH_M < 0.03 < GRIPPER.finger_length - TCP_DEPTH_M
    assert GRIPPER.max_opening >= 0.09
    assert 0.08 <= GRIPPER.finger_length <= 0.09


def test_mjcf_parts_embed_and_fingers_couple():
    p = robot_mjcf_parts(base_pos=(0.1, 0.0, 0.0))
    xml = (f'<mujoco><compiler angle="radian"/><default>{p.default}</default><worldbody>{p.worldbody}'
           f"</worldbody><actuator>{p.actuator}</actuator><equality>{p.equality}</equality>"
           f"<contact>{p.contact}</contact></mujoco>")
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:6] = d.ctrl[:6] = Q_WAIT
    d.ctrl[6] = GRIPPER.max_opening / 2
    for _ in range(500):
        mujoco.mj_step(m, d)
    assert d.qpos[6] == pytest.approx(d.qpos[7], abs=1e-3)
    assert d.qpos[6] > 0.04
    assert np.abs(d.qpos[:6] - Q_WAIT).max() < 1e-2


def test_bad_joint_vector_named():
    with pytest.raises(InvalidJointsError, match="nan"):
        tcp_pose([0, 0, float("nan"), 0, 0, 0])
    with pytest.raises(InvalidJointsError, match="6 joint values"):
        tcp_pose([0, 0, 0])
    with pytest.raises(InvalidJointsError, match=r"inf at index \(5,\)"):
        validate_q([0, 0, 0, 0, 0, float("inf")])
    with pytest.raises(InvalidJointsError, match=r"inf at index \(1, 4\)"):
        validate_q([[0] * 6, [0, 0, 0, 0, float("-inf"), 0]])
    big = np.full(6, 1e308)  # the sum overflows, the values are finite
    assert validate_q(big) is big
