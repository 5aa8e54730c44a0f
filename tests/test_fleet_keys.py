"""One cell of a fleet's recording: its own keys, and the shared workers' requests and replies it made."""

from __future__ import annotations

import json

from common.fleet_keys import cell_of, in_cell


def _rid(rid: str) -> bytes:
    return json.dumps({"request_id": rid}).encode()


def test_a_cell_has_its_keys_and_its_requests_to_the_workers():
    mine = ["binpick/cell0/sim/joint_state", "binpick/cell0/cell/event", "binpick/tap/cell0/sim/scan/reply",
            "binpick/log/cell0/cell", "binpick/config/cell0/sim", "binpick/alive/cell0/sim"]
    theirs = ["binpick/cell1/sim/joint_state", "binpick/tap/cell1/sim/scan/reply", "binpick/cell10/cell/event",
              "binpick/tap/cell10/sim/scan/reply", "binpick/log/recognition/w0", "binpick/recognition/w0/load",
              "binpick/alive/router", "other/cell0/x"]
    assert all(in_cell("cell0", t, b"{}") for t in mine)
    assert not any(in_cell("cell0", t, b"{}") for t in theirs)
    tap = "binpick/tap/recognition/w1/recognize/reply"
    assert in_cell("cell0", tap, _rid("cell0-ab12")) and not in_cell("cell1", tap, _rid("cell0-ab12"))
    assert not in_cell("cell0", tap, _rid("cell01-ab12")) and not in_cell("cell0", tap, b"not json")


def test_without_a_cell_everything_is_kept():
    assert in_cell("", "binpick/sim/joint_state", b"{}") and in_cell("", "anything", b"")


def test_the_cell_a_key_belongs_to():
    assert cell_of("binpick/cell1/sim/joint_state", b"{}") == "cell1"
    assert cell_of("binpick/tap/cell0/sim/scan/reply", b"{}") == "cell0"
    assert cell_of("binpick/tap/grasp/w0/plan/reply", _rid("cell1-ff")) == "cell1"
    for shared in ("binpick/sim/joint_state", "binpick/tap/sim/scan/reply", "binpick/log/grasp/w0",
                   "binpick/tap/grasp/w0/plan/reply", "binpick/alive/router", "binpick/cellar/x"):
        assert cell_of(shared, _rid("abc")) == "", shared


def test_a_fleets_foxglove_channels_are_per_cell_and_a_single_cells_as_before():
    from common.foxglove import FoxgloveMapper
    from common.messages.sim import JointState
    from common.robot import Q_WAIT

    js = JointState(q_rad=tuple(Q_WAIT), qd_rad_s=(0.0,) * 6, t_sim_s=0.0,
                    gripper_opening_m=0.05).model_dump_json().encode()
    fox = FoxgloveMapper()
    assert [m.topic for m in fox.map("binpick/sim/joint_state", "binpick.JointState", js, 1)] == ["/tf"]
    assert [m.topic for m in fox.map("binpick/cell1/sim/joint_state", "binpick.JointState", js, 2)] == ["/cell1/tf"]


def test_a_request_id_is_read_from_the_start_of_a_large_payload():
    big = b'{"request_id":"cell1-ab","scans":"' + b"x" * 2_000_000 + b'"}'
    assert cell_of("binpick/tap/recognition/w0/recognize/request", big) == "cell1"
