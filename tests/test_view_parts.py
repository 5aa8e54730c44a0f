"""A user's part in the viewers: the recorder writes the catalogue's parts into the file's metadata, and Rerun
and Foxglove draw the part as its mesh (not a placeholder cube), wherever its catalogue was."""

from __future__ import annotations

import numpy as np
import pytest
from mesh_parts import make_catalogue

from common.bus_memory import MemoryBus
from common.messages.base import Pose
from common.messages.sim import ObjectState, Truth
from common.parts.lookup import PARTS_METADATA, recording_parts
from common.recording import read_summary
from common.se3 import make_T
from common.view import convert, rrd_entities
from foxglove_checks import foxglove_channels
from services.recorder.config import RecorderConfig
from services.recorder.service import register


def _truth(z: float) -> Truth:
    T = make_T(np.eye(3), np.array([0.5, 0.0, z]))
    return Truth(t_sim_s=z, objects=(ObjectState(name="angle_0", model_id="l_angle", T_base_object=Pose.from_matrix(T)),
                                     ObjectState(name="cyl_0", model_id="cylinder_r30_l150",
                                                 T_base_object=Pose.from_matrix(T))))


def _record(tmp_path, catalogue: str | None):
    path = tmp_path / ("with.mcap" if catalogue else "without.mcap")
    with MemoryBus() as bus:
        finish = register(bus, RecorderConfig(path=path, catalogue=catalogue))
        bus.announce("sim")
        for i in range(3):
            bus.publish("sim/truth", _truth(0.05 + 0.01 * i))
        finish()
    return path


def test_a_users_part_is_its_mesh_in_rerun_and_foxglove(tmp_path):
    cat = make_catalogue(tmp_path)
    path = _record(tmp_path, str(tmp_path / "parts"))
    parts = recording_parts(read_summary(path).metadata)
    assert parts["l_angle"]["shape"] == "mesh" and parts["l_angle"]["file"].startswith(str(tmp_path))
    assert "cylinder_r30_l150" in parts

    # Foxglove: the L-angle's triangles (its mesh, every triangle), the cylinder its primitive, each in its own
    # frame; the three truth messages move the frames (/truth/tf), the triangles are sent once
    fox = foxglove_channels(path)
    assert len(fox["/scene/truth"]) == 1 and len(fox["/truth/tf"]) == 3
    ents = {e.id: e for e in fox["/scene/truth"][0].entities}
    tri = ents["angle_0"].triangles[0].points
    assert len(tri) == 3 * len(cat.get("l_angle").triangles) and not ents["angle_0"].cubes
    assert ents["angle_0"].frame_id == "truth/angle_0" and ents["angle_0"].frame_locked
    assert len(ents["cyl_0"].cylinders) == 1
    last = {t.child_frame_id: t for t in fox["/truth/tf"][-1].transforms}
    assert last["truth/angle_0"].parent_frame_id == "base_link"
    assert last["truth/angle_0"].translation.z == pytest.approx(0.07)

    # Rerun: the mesh with its label beside it (a box or a cylinder carries its label itself)
    ents = rrd_entities(convert(path, tmp_path / "with.rrd").path)
    assert {"/world/truth/angle_0", "/world/truth/angle_0/label", "/world/truth/cyl_0"} <= ents
    assert "/world/truth/cyl_0/label" not in ents


def test_without_the_catalogue_the_part_is_a_placeholder(tmp_path):
    path = _record(tmp_path, None)
    assert PARTS_METADATA not in read_summary(path).metadata
    ents = {e.id: e for e in foxglove_channels(path)["/scene/truth"][-1].entities}
    assert len(ents["angle_0"].cubes) == 1 and not ents["angle_0"].triangles
    assert "/world/truth/angle_0/label" not in rrd_entities(convert(path, tmp_path / "without.rrd").path)
