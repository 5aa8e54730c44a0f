"""The sim core without a bus: scans on the true surfaces, a scripted grasp that holds, contacts by name."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages.base import Pose
from common.messages.sim import ExecuteRequest, GripperEvent, ResetRequest, ScanRequest
from common.robot import Q_WAIT
from common.se3 import inv, transform_points
from sim.core import SimCore
from sim.scene import paper_scene
from sim.scripted import pick_request, top_down_grasp_pose


@pytest.fixture(scope="module")
def core() -> SimCore:
    return SimCore()


def _surface_distance(core: SimCore, points: np.ndarray) -> np.ndarray:
    """Distance [m] of each point to the nearest true surface (objects, table top, walls as boxes)."""
    w = core.world
    best = np.abs(points[:, 2] - w.scene.table.top_z_m)
    for T, mid in zip(w.object_poses(), w.object_models, strict=True):
        local = transform_points(inv(T), points)
        best = np.minimum(best, np.abs(core.catalogue.get(mid).signed_distance(local)))
    m, d = w.model, w.data
    for g in range(m.ngeom):
        if m.geom(g).name.startswith(("bin_", "dropoff_")):
            local = (points - d.geom_xpos[g]) @ d.geom_xmat[g].reshape(3, 3)
            q = np.abs(local) - m.geom_size[g]
            sd = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
            best = np.minimum(best, np.abs(sd))
    return best


def test_scan_points_lie_on_true_surfaces(core):
    rep = core.scan(ScanRequest())
    assert rep.ok, rep.reason
    sigma = core.world.scene.lrf.sigma_m
    assert rep.view_names == ("front", "up", "left", "right")
    assert sum(rep.view_counts) == len(rep.points) == len(rep.origins) > 20000
    assert len(rep.T_base_sensor) == sum(rep.line_counts) == 4 * core.world.scene.lrf.lines_per_view
    dist = _surface_distance(core, rep.points.astype(float))
    assert np.mean(dist < 4 * sigma) > 0.999 and dist.max() < 6 * sigma
    # origins are the line's sensor poses, and the ray from each origin is within the range limits
    starts = {tuple(np.round(p.position_m, 5)) for p in rep.T_base_sensor}
    assert {tuple(o) for o in np.round(rep.origins.astype(float), 5)[::97]} <= starts
    r = np.linalg.norm(rep.points - rep.origins, axis=1)
    assert r.max() < 4.0 + 6 * sigma
    # enough of the cloud is on the objects (the paper's ~9000 points from 4 views)
    on_obj = np.zeros(len(rep.points), bool)
    for T, mid in zip(core.world.object_poses(), core.world.object_models, strict=True):
        local = transform_points(inv(T), rep.points.astype(float))
        on_obj |= np.abs(core.catalogue.get(mid).signed_distance(local)) < 4 * sigma
    assert on_obj.sum() > 5000


def test_same_spec_and_seed_give_identical_scans():
    core = SimCore()
    a = core.scan(ScanRequest(viewpoints=("up",)))
    core.reset(ResetRequest(scene=paper_scene()))
    b = core.scan(ScanRequest(viewpoints=("up",)))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.origins, b.origins)
    c = core.scan(ScanRequest(viewpoints=("up",)))  # the noise runs on: a second scan differs
    assert not np.array_equal(a.points, c.points)
    core.reset(ResetRequest(scene=paper_scene(seed=5)))
    d = core.scan(ScanRequest(viewpoints=("up",)))
    assert not np.array_equal(a.points, d.points)


def test_unknown_viewpoint_is_an_expected_failure(core):
    rep = core.scan(ScanRequest(viewpoints=("behind",)))
    assert not rep.ok and "behind" in rep.reason and "front" in rep.reason


def test_scripted_grasp_lifts_and_holds_without_slip():
    core = SimCore()
    w = core.world
    k = w.object_index("cyl_top")
    req = pick_request(w.robot.q, top_down_grasp_pose(w.object_poses()[k]), "cyl_top", hold_s=2.0)
    t_hold = req.times_s[-2]
    rel: list[np.ndarray] = []

    def on_state(_js):
        if w.data.time - t0 >= t_hold:
            rel.append(inv(w.robot.tcp_pose()) @ w.object_poses()[k])

    t0 = w.data.time
    core.on_joint_state = on_state
    rep = core.execute(req)
    assert rep.ok and rep.completed, rep.reason
    assert rep.held == "cyl_top" and rep.lifted_m > 0.12
    assert not [c for c in rep.contacts if c.other != "cyl_top"], rep.contacts
    assert len(rel) > 90  # 2 s at 50 Hz
    slip = np.linalg.norm(rel[-1][:3, 3] - rel[0][:3, 3])
    assert slip < 0.002
    assert rep.tracking_error_final_rad < 0.01


def test_open_to_a_width_is_the_servo_target_and_the_grasp_still_holds():
    """The gripper opened to 80 mm (a 60 mm cylinder plus 10 mm each side) before the approach: the gap is
    80 mm when the fingers arrive, and the grasp holds without slip as with the full opening."""
    core = SimCore()
    w = core.world
    k = w.object_index("cyl_top")
    req = pick_request(w.robot.q, top_down_grasp_pose(w.object_poses()[k]), "cyl_top", hold_s=1.0)
    req = req.model_copy(update={"gripper": (GripperEvent(time_s=0.0, command="open", width_m=0.08),
                                             *req.gripper)})
    t_close, t_hold = req.gripper[1].time_s, req.times_s[-2]
    gap, rel = [], []

    def on_state(_js):
        t = w.data.time - t0
        if t_close - 0.3 <= t < t_close:
            gap.append(w.robot.gripper_opening_m)
        if t >= t_hold:
            rel.append(inv(w.robot.tcp_pose()) @ w.object_poses()[k])

    t0 = w.data.time
    core.on_joint_state = on_state
    rep = core.execute(req)
    assert rep.ok and rep.held == "cyl_top" and rep.lifted_m > 0.12, rep.reason
    assert not [c for c in rep.contacts if c.other != "cyl_top"], rep.contacts
    assert gap and np.allclose(gap, 0.08, atol=0.002), gap[:3]
    assert np.linalg.norm(rel[-1][:3, 3] - rel[0][:3, 3]) < 0.002


def test_a_width_only_goes_with_open():
    with pytest.raises(ValueError, match="only for 'open'"):
        GripperEvent(time_s=0.0, command="close", width_m=0.05)
    assert GripperEvent(time_s=0.0, command="open").width_m is None  # old requests: fully open


def test_driving_into_a_neighbour_reports_it_by_name():
    core = SimCore()
    w = core.world
    T = w.object_poses()[w.object_index("cyl_left")]
    G = top_down_grasp_pose(T)
    G[2, 3] -= 0.015  # 15 mm into the object: the fingers come down on it
    G[:3, :2] = G[:3, [1, 0]] * np.array([1, -1])  # turned 90 deg: fingers along the axis, onto the body
    req = pick_request(w.robot.q, G, target="cyl_top", hold_s=0.2)
    rep = core.execute(req)
    names = {(c.robot_part, c.other) for c in rep.contacts}
    assert any(o == "cyl_left" for _, o in names), names
    assert all(c.first_time_s > 0 for c in rep.contacts)


def test_trajectory_must_start_at_the_current_joints(core):
    q = np.vstack([Q_WAIT + 0.5, Q_WAIT])
    rep = core.execute(ExecuteRequest(times_s=(0.0, 1.0), q_rad=q))
    assert not rep.ok and "current joints" in rep.reason
    rep = core.execute(ExecuteRequest(times_s=(0.0, 1.0), q_rad=np.vstack([Q_WAIT, Q_WAIT]), target="nope"))
    assert not rep.ok and "nope" in rep.reason


def test_placed_scan_carries_a_held_object_and_restores_it():
    core = SimCore()
    w = core.world
    k = w.object_index("cyl_top")
    rep = core.execute(pick_request(w.robot.q, top_down_grasp_pose(w.object_poses()[k]), "cyl_top", hold_s=0.2))
    assert rep.held == "cyl_top"
    before = w.object_poses()
    q_before = w.robot.q
    scan = core.scan(ScanRequest(viewpoints=("up",)))
    assert scan.ok
    assert np.array_equal(w.object_poses(), before) and np.array_equal(w.robot.q, q_before)


def test_pushing_into_the_table_is_a_protective_stop():
    core = SimCore()
    G = np.eye(4)
    G[:3, :3] = np.diag([1.0, -1.0, -1.0])
    G[:3, 3] = (0.40, -0.25, -0.06)  # 6 cm below the table top
    rep = core.execute(pick_request(core.world.robot.q, G, None, hold_s=0.5))
    assert not rep.ok and not rep.completed and "protective stop" in rep.reason
    assert any(c.other == "table" for c in rep.contacts)
    assert rep.objects and rep.held is None


def test_scan_from_a_joint_space_sweep_and_a_scene_file(tmp_path):
    from common.messages.sim import JointSweep
    from sim.config import SimConfig
    from sim.scene import write_random_scene

    path = tmp_path / "pile.json"
    write_random_scene(6, 3, path)
    core = SimCore(SimConfig(scene_file=str(path)))
    assert len(core.world.object_names) == 6 and core.world.scene.bin is not None
    up = core.scanner.sweep(core.world, "up", core.world.scene.lrf.lines_per_view)
    js = JointSweep(name="mine", q_start_rad=tuple(up.q_rad[0]), q_end_rad=tuple(up.q_rad[-1]))
    rep = core.scan(ScanRequest(viewpoints=(), sweeps=(js,)))
    assert rep.ok and rep.view_names == ("mine",) and rep.view_counts[0] > 1000


def test_a_target_pose_names_the_nearest_object_and_hides_its_contacts():
    core = SimCore()
    w = core.world
    T = w.object_poses()[w.object_index("cyl_left")]
    G = top_down_grasp_pose(T)
    G[2, 3] -= 0.015  # the fingers come down on the body: contacts with the target only
    G[:3, :2] = G[:3, [1, 0]] * np.array([1, -1])
    req = pick_request(w.robot.q, G, target=None, hold_s=0.0)
    near = T[:3, 3] + np.array([0.008, -0.005, 0.004])  # a detection a few mm off
    rep = core.execute(req.model_copy(update={"target_pose": Pose(position_m=tuple(near))}))
    assert rep.target == "cyl_left"
    assert "cyl_left" not in {c.other for c in rep.contacts}


def test_a_target_pose_far_from_every_object_matches_none(core):
    q = np.vstack([core.world.robot.q, core.world.robot.q])
    rep = core.execute(ExecuteRequest(times_s=(0.0, 0.1), q_rad=q, settle_s=0.0,
                                      target_pose=Pose(position_m=(0.2, 0.3, 0.05))))
    assert rep.ok and rep.target is None
    rep = core.execute(ExecuteRequest(times_s=(0.0, 0.1), q_rad=q, settle_s=0.0, target="cyl_top",
                                      target_pose=Pose(position_m=(0.2, 0.3, 0.05))))
    assert rep.target == "cyl_top"  # a name wins over a pose
