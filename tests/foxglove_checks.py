"""Reading a recording's Foxglove channels as a Foxglove client would: every message of every ``foxglove.*``
channel decoded with the schema stored in the file (protobuf, via mcap-protobuf-support), after checking that
schema is foxglove-sdk's own; helpers that check a decoded message's fields."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from foxglove import messages as fm
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

FLOAT32 = 7  # foxglove.PackedElementField.NumericType.FLOAT32


def foxglove_channels(path: str | Path) -> dict[str, list]:
    """topic -> decoded messages of every foxglove.* channel of a finished MCAP."""
    out: dict[str, list] = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = []
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            if schema.name.startswith("foxglove."):
                sdk = getattr(fm, schema.name.removeprefix("foxglove.")).get_schema()
                assert (schema.encoding, schema.data) == (sdk.encoding, bytes(sdk.data)), schema.name
                assert ch.message_encoding == "protobuf", ch.topic
                topics.append(ch.topic)
        for _schema, channel, _msg, decoded in reader.iter_decoded_messages(topics=topics, log_time_order=True):
            out[channel.topic].append(decoded)
    return dict(out)


def robot_description(path: str | Path) -> tuple[str, str]:
    """(the URDF on /robot_description, the robot.urdf attachment)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        (msg,) = [json.loads(m.data)["data"] for _s, _c, m in reader.iter_messages(topics=["/robot_description"])]
        (att,) = [a.data.decode() for a in reader.iter_attachments() if a.name == "robot.urdf"]
    return msg, att


def cloud_points(pc) -> np.ndarray:
    """A foxglove.PointCloud's (N, 3) points, after checking it is packed float32 x, y, z in base_link."""
    assert pc.frame_id == "base_link" and pc.point_stride == 12
    assert [(f.name, f.offset, f.type) for f in pc.fields] == [("x", 0, FLOAT32), ("y", 4, FLOAT32),
                                                                ("z", 8, FLOAT32)]
    assert len(pc.data) % 12 == 0
    return np.frombuffer(pc.data, dtype="<f4").reshape(-1, 3)


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def pose_matrix(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_matrix(p.orientation)
    T[:3, 3] = (p.position.x, p.position.y, p.position.z)
    return T


def frame_in_base(tfs, child: str) -> np.ndarray:
    """T_base_<child> composed from one foxglove.FrameTransforms (its transforms form a tree from base_link)."""
    by_child = {t.child_frame_id: t for t in tfs.transforms}
    T = np.eye(4)
    while child != "base_link":
        t = by_child[child]
        A = np.eye(4)
        A[:3, :3] = quat_matrix(t.rotation)
        A[:3, 3] = (t.translation.x, t.translation.y, t.translation.z)
        T = A @ T
        child = t.parent_frame_id
    return T


def entities(update) -> dict:
    """A foxglove.SceneUpdate's entities by id (after checking each is in base_link, or a true part in its own
    frame, truth/<name>, which /truth/tf moves)."""
    assert all(e.frame_id in ("base_link", f"truth/{e.id}") for e in update.entities)
    return {e.id: e for e in update.entities}
