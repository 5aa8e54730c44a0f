"""A fleet's pieces without a bus: the programs the supervisor runs, each process's place and keys, the cells'
grants, and that a single cell stays as it was."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from common.bus_memory import MemoryBus
from common.errors import ConfigError
from common.fleet_bus import FleetBus, FleetRole
from common.messages.base import Reply
from common.messages.infra import StatusRequest, WorkerLoad
from common.security import Credentials, ensure_credentials, render_acl, stack_policy
from common.supervisor import SERVICES, StackSpec, render_config, stack_programs
from conftest import REPO


def test_a_single_cell_is_the_stack_as_before(tmp_path):
    spec = StackSpec(run_dir=tmp_path)
    progs = stack_programs(spec)
    assert [p.name for p in progs] == list(SERVICES)
    assert all(p.identity == p.name == p.alive == p.service and p.env == {} for p in progs)
    conf = render_config(spec)
    assert "BINPICK_CELL" not in conf and "BINPICK_WORKER" not in conf and "BINPICK_POOL" not in conf


def test_a_fleets_programs_identities_and_places(tmp_path):
    progs = {p.name: p for p in stack_programs(StackSpec(run_dir=tmp_path, cells=2, workers=3))}
    assert set(progs) == {"router", "recorder", *(f"{k}_w{i}" for k in ("recognition", "grasp", "path")
                                                  for i in range(3)),
                          "cell0_sim", "cell0_cell", "cell1_sim", "cell1_cell"}
    assert progs["grasp_w2"][1:] == ("grasp", "grasp", "grasp/w2", {"BINPICK_WORKER": "w2"})
    assert progs["cell1_sim"][1:] == ("sim", "cell1_sim", "cell1/sim", {"BINPICK_CELL": "cell1"})
    assert progs["cell1_cell"][1:] == ("cell", "cell1", "cell1/cell", {"BINPICK_CELL": "cell1", "BINPICK_POOL": "1"})
    one = {p.name: p for p in stack_programs(StackSpec(run_dir=tmp_path, cells=1, workers=2))}
    assert one["cell"].identity == "cell" and one["cell"].env == {"BINPICK_POOL": "1"} and one["sim"].env == {}


def test_a_process_knows_its_place_from_its_environment():
    role = FleetRole.from_env({"BINPICK_CELL": "cell3", "BINPICK_POOL": "1"})
    assert role.service_name("sim") == "cell3/sim" and role.service_name("recorder") == "recorder"
    assert FleetRole.from_env({"BINPICK_WORKER": "w1"}).service_name("path") == "path/w1"
    assert not FleetRole.from_env({}).in_fleet
    bus = MemoryBus()
    assert FleetRole.from_env({}).wrap(bus) is bus
    with pytest.raises(ConfigError, match="BINPICK_CELL='Cell 0'"):
        FleetRole.from_env({"BINPICK_CELL": "Cell 0"})


def test_a_cells_keys_are_under_its_name_and_a_workers_under_its_own():
    hub: dict = {}
    sim = FleetBus(MemoryBus(hub), cell="cell0")
    assert sim.key("sim/execute") == "binpick/cell0/sim/execute"
    assert sim.key("binpick/cell/event") == "binpick/cell0/cell/event"
    assert sim.key("recognition/recognize") == "binpick/recognition/recognize"
    sim.serve("sim/probe", StatusRequest, lambda _r: Reply(reason="cell0's sim"))
    assert "binpick/cell0/sim/probe" in hub["queryables"] and "binpick/sim/probe" not in hub["queryables"]
    assert FleetBus(MemoryBus(hub), cell="cell0").call("sim/probe", StatusRequest(), Reply).reason == "cell0's sim"
    worker = FleetBus(MemoryBus(hub), worker="w1")
    loads = []
    worker.subscribe("grasp/*/load", WorkerLoad, loads.append)
    worker.serve("grasp/probe", StatusRequest, lambda _r: Reply(reason="w1"))
    assert {"binpick/grasp/w1/probe", "binpick/grasp/probe"} <= set(hub["queryables"])
    assert MemoryBus(hub).call("grasp/probe", StatusRequest(), Reply).reason == "w1"
    assert [(m.depth, m.served) for m in loads] == [(0, 0), (1, 0), (0, 1)]


def test_each_cell_is_granted_only_its_own_keys():
    policy = stack_policy(("cell0", "cell1"))
    grants = {g.identity: g for g in policy.grants}
    assert grants["cell0"].queries[0] == "cell0/sim/*" and grants["cell0_sim"].serves == ("cell0/sim",)
    acl = render_acl(policy, "ns")
    keys = {k for r in acl["rules"] if r["id"].startswith(("cell0:", "cell0_sim:")) for k in r["key_exprs"]}
    assert not any("cell1" in k for k in keys)
    assert "ns/binpick/cell0/sim/*" in keys and "ns/binpick/sim/*" not in keys
    assert set(policy.identities()) - set(stack_policy().identities()) == {"cell0", "cell0_sim", "cell1",
                                                                           "cell1_sim"}


def test_an_existing_credentials_dir_gets_the_grants_of_today_with_its_passwords(tmp_path):
    from common.security.policy import Policy

    root = tmp_path / "security"
    old = Policy(grants=tuple(g for g in stack_policy().grants if g.identity != "operator"))
    cred = ensure_credentials(root, old)
    before = cred.identity("recorder")
    cred = ensure_credentials(root, stack_policy(("cell0",)))
    assert cred.identity("recorder") == before
    assert set(Credentials(root).policy().grants) == set(stack_policy(("cell0",)).grants)
    assert Path(cred.identity_file("cell0_sim")).exists()


def test_up_refuses_a_count_out_of_range_in_one_line():
    for bad in ("0", "two", "17"):
        p = subprocess.run([sys.executable, "-m", "cli.main", "up", "--cells", bad], cwd=REPO,
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and "--cells must be" in p.stderr and "Traceback" not in p.stderr
