"""The Foxglove mapping (common.foxglove): each binpick message type becomes Foxglove messages whose bytes decode
with foxglove-sdk's schema and carry the binpick values; the arm's frames compose to the kinematics' poses; the
URDF with visuals is the robot pinocchio builds."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from common.collision.primitives import bin_walls
from common.foxglove import FoxgloveMapper, schema_specs
from common.foxglove.robot import LINKS, link_frames, viewer_urdf
from common.kinematics import lrf_pose, pin_model, tcp_pose
from common.messages import wire_name
from common.messages.base import Pose
from common.messages.infra import LogRecord
from common.messages.recognition import Detection, RecognizeReply, RecognizeRequest, Scan
from common.messages.sim import BoxSpec, JointState, ObjectSpec, ResetRequest, ScanReply, SceneSpec
from common.se3 import make_T, rot_y
from foxglove_checks import cloud_points, entities, frame_in_base, pose_matrix
from services.grasp.config import GraspConfig
from services.grasp.core import plan_grasps
from services.grasp.scenes import lying, request


def _decoder(name: str):
    """The message class of a Foxglove schema, built from the schema bytes alone (as a client does)."""
    spec = schema_specs()[name]
    fds = descriptor_pb2.FileDescriptorSet.FromString(spec.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _map(mapper: FoxgloveMapper, msg, topic: str = "binpick/x") -> list[tuple[str, str, object]]:
    out = mapper.map(topic, wire_name(type(msg)), msg.model_dump_json().encode(), 1_000)
    return [(m.topic, m.schema.name, _decoder(m.schema.name).FromString(m.data)) for m in out]


def test_schemas_are_foxglove_sdks_protobuf_ones():
    from foxglove import messages as fm

    specs = schema_specs()
    for name in ("foxglove.PointCloud", "foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.Log"):
        sdk = getattr(fm, name.split(".")[1]).get_schema()
        assert (specs[name].encoding, specs[name].data, specs[name].message_encoding) == (
            "protobuf", bytes(sdk.data), "protobuf")
    assert specs["std_msgs/String"].message_encoding == "json"


def test_link_frames_compose_to_the_kinematics_tcp_and_lrf():
    rng = np.random.default_rng(0)
    m = FoxgloveMapper()
    for q in rng.uniform(-np.pi, np.pi, (20, 6)):
        (topic, schema, tfs), = _map(m, JointState(t_sim_s=0.0, q_rad=tuple(q), qd_rad_s=(0.0,) * 6,
                                                   gripper_opening_m=0.05))
        assert (topic, schema) == ("/tf", "foxglove.FrameTransforms")
        assert np.allclose(frame_in_base(tfs, "tcp"), tcp_pose(q), atol=1e-12)
        assert np.allclose(frame_in_base(tfs, "lrf"), lrf_pose(q), atol=1e-12)
    frames = link_frames(np.zeros(6))
    assert [f[:2] for f in frames[:6]] == list(itertools.pairwise(LINKS))


def test_viewer_urdf_is_the_kinematic_robot_with_a_visual_per_shape():
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    urdf = viewer_urdf()
    model, ref = pin.buildModelFromXML(urdf), pin_model()
    q = np.random.default_rng(1).uniform(-2, 2, 6)
    da, db = model.createData(), ref.createData()
    for mdl, d in ((model, da), (ref, db)):
        pin.forwardKinematics(mdl, d, q)
        pin.updateFramePlacements(mdl, d)
    for name in (*LINKS, "flange", "tcp", "lrf"):
        assert np.allclose(da.oMf[model.getFrameId(name)].homogeneous, db.oMf[ref.getFrameId(name)].homogeneous)
    root = ET.fromstring(urdf)
    visuals = {link.get("name"): len(link.findall("visual")) for link in root.iter("link")}
    assert all(visuals[link] >= 1 for link in LINKS) and visuals["flange"] == 4  # palm, two fingers, LRF
    assert {g.tag for g in root.iter("geometry") for g in g} == {"box", "cylinder", "sphere"}
    from common.robot import GRIPPER

    palm = next(v for v in root.iter("visual") if v.get("name") == "palm")
    assert [float(x) for x in palm.find("geometry/box").get("size").split()] == pytest.approx(
        [2 * h for h in GRIPPER.palm_half])
    assert [float(x) for x in palm.find("origin").get("xyz").split()] == pytest.approx(
        [0.0, 0.0, GRIPPER.palm_depth / 2])


def test_scan_reply_gives_one_cloud_per_view_with_its_points():
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, (30, 3)).astype(np.float32)
    poses = tuple(Pose.from_matrix(make_T(t=np.array([0.1 * i, 0.0, 0.5]))) for i in range(5))
    reply = ScanReply(points=pts, origins=pts, view_names=("front", "up"), view_counts=(10, 20),
                      T_base_sensor=poses, line_counts=(2, 3))
    out = _map(FoxgloveMapper(), reply)
    assert [t for t, _, _ in out] == ["/scan/front", "/scan/up", "/scene/scan"]
    assert np.array_equal(cloud_points(out[0][2]), pts[:10]) and np.array_equal(cloud_points(out[1][2]), pts[10:])
    lines = entities(out[2][2])["sensor_path"].lines
    assert [len(line.points) for line in lines] == [2, 3]


def test_fitted_parts_their_model_from_the_request_and_vanished_ones_deleted(tmp_path):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_box(0.02, 0.04, 0.1)
    mesh.translate((-0.01, -0.02, -0.05))
    o3d.io.write_triangle_mesh(str(tmp_path / "part.obj"), mesh)
    m = FoxgloveMapper()
    pts = np.zeros((5, 3), np.float32)
    _map(m, RecognizeRequest(scans=[Scan(points=pts, origins=pts)], model_ids=["bracket", "cylinder_r30_l150"],
                             models={"bracket": {"shape": "mesh", "file": str(tmp_path / "part.obj")}}))

    def det(mid, x):
        return Detection(model_id=mid, T_base_object=Pose.from_matrix(make_T(rot_y(0.3), np.array([x, 0, 0.03]))),
                         e_mm=1.5, n_model_points=10, inlier_fraction=0.9, n_explained=10, see_through=0.0)

    (_, schema, upd), = _map(m, RecognizeReply(detections=[det("cylinder_r30_l150", 0.5), det("bracket", 0.6)]))
    ents = entities(upd)
    assert schema == "foxglove.SceneUpdate" and set(ents) == {"obj0", "obj1"} and not upd.deletions
    cyl = ents["obj0"].cylinders[0]
    assert (cyl.size.x, cyl.size.z) == pytest.approx((0.06, 0.15))
    assert np.allclose(pose_matrix(cyl.pose), det("cylinder_r30_l150", 0.5).T_base_object.to_matrix())
    tri = ents["obj1"].triangles[0]
    assert len(tri.points) == 3 * 12  # a box: 12 triangles
    assert "e=1.5 mm" in ents["obj0"].texts[0].text
    (_, _, upd), = _map(m, RecognizeReply(detections=[det("cylinder_r30_l150", 0.5)]))
    assert set(entities(upd)) == {"obj0"} and [d.id for d in upd.deletions] == ["obj1"]


def test_reset_draws_the_table_the_bin_walls_and_the_dropoff():
    m = FoxgloveMapper()
    (_, _, upd), = _map(m, ResetRequest())  # the paper scene: no bin
    assert set(entities(upd)) == {"table", "dropoff"} and [d.id for d in upd.deletions] == ["bin"]
    box = BoxSpec(center_xy_m=(0.5, 0.1), inner_size_xy_m=(0.3, 0.2), walls=("near", "far", "left"))
    scene = SceneSpec(objects=(ObjectSpec(name="a", model_id="cylinder_r30_l150",
                                          T_base_object=Pose.from_matrix(lying(0.5, 0.1, 0.03))),),
                      bin=box, dropoff=None)
    (_, _, upd), = _map(m, ResetRequest(scene=scene))
    walls = entities(upd)["bin"].cubes
    ref = [o for o in bin_walls((0.5, 0.1, 0.0), 0.3, 0.2, box.wall_height_m, box.wall_thickness_m)
           if o.name != "wall_-y"]  # the right wall is not in the spec
    assert len(walls) == 3 and [d.id for d in upd.deletions] == ["dropoff"]
    for w, o in zip(walls, ref, strict=True):
        assert np.allclose(pose_matrix(w.pose), o.T_base_obstacle)
        assert (w.size.x, w.size.y, w.size.z) == pytest.approx(tuple(2 * np.asarray(o.size)))


def test_grasps_ranked_rejected_by_reason_and_the_hand():
    objs = [("t", "cylinder", lying(0.54, 0.0, 0.03)), ("o", "cylinder", lying(0.54, 0.1, 0.03))]
    reply = plan_grasps(request("t", objs, exhaustive=True), GraspConfig())
    assert reply.ok and len(reply.rejections) > 0
    (topic, _, upd), = _map(FoxgloveMapper(), reply)
    ents = entities(upd)
    assert topic == "/scene/grasps" and len(ents["ranked"].arrows) == len(reply.grasps)
    a = ents["ranked"].arrows[0]
    T = pose_matrix(a.pose)
    g = reply.grasps[0].T_base_hand.to_matrix()
    assert np.allclose(T[:3, 0], g[:3, 2], atol=1e-9)  # the arrow points along the approach Z_E ...
    assert np.allclose(T[:3, 3] + (a.shaft_length + a.head_length) * T[:3, 0], g[:3, 3], atol=1e-9)  # to the TCP
    line = ents["rejected"].lines[0]
    assert len(line.points) == 2 * len(reply.rejections) == len(line.colors)
    assert len({(c.r, c.g, c.b) for c in line.colors}) == len(set(reply.rejections.reason))
    assert len(ents["chosen_hand"].cubes) == 4  # palm, fingers at the grasp's opening, LRF housing


def test_logs_keep_their_level_and_service_and_bad_payloads_are_counted():
    m = FoxgloveMapper()
    for level, want in (("INFO", 2), ("WARNING", 3), ("ERROR", 4), ("CRITICAL", 5), ("NOTSET", 0)):
        (topic, _, log), = _map(m, LogRecord(service="grasp", level=level, logger="services.grasp", message="hi",
                                             pid=1))
        assert (topic, log.level, log.name, log.file, log.message) == ("/log", want, "grasp", "services.grasp", "hi")
    assert m.map("binpick/log/x", "binpick.LogRecord", b'{"not": "a log"}', 0) == [] and m.failed == 1
    assert m.map("binpick/x", "binpick.StatusRequest", b"{}", 0) == [] and not FoxgloveMapper.wants("binpick.X")
    desc = m.robot_description(5)
    assert desc.topic == "/robot_description" and json.loads(desc.data)["data"] == viewer_urdf()
