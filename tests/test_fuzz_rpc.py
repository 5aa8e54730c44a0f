"""A fuzz test over every RPC key of a running stack: malformed payloads (not JSON, wrong types, every field of a
valid request replaced by a value of the wrong kind or range, NaN and huge numbers, random bytes, deep nesting,
bad UTF-8) each get an error reply; no process crashes or restarts; a valid call afterwards is answered."""

from __future__ import annotations

import json
import random
import uuid

import numpy as np
import pytest

from common.bus import Bus
from common.bus_config import BusConfig
from common.messages.base import Pose
from common.messages.cell import RunRequest
from common.messages.grasp import GraspObject, GraspRequest
from common.messages.infra import StatusRequest
from common.messages.path import PathGrasp, PathRequest
from common.messages.recognition import RecognizeRequest, Scan
from common.messages.sim import ClearStopRequest, ExecuteRequest, RenderRequest, ResetRequest, ScanRequest
from common.robot import Q_WAIT
from common.supervisor import SERVICES, StackSpec, Supervisor
from conftest import free_port

_CLOUD = np.random.default_rng(0).uniform(-0.05, 0.05, (50, 3)).astype(np.float32)


def _valid() -> dict[str, tuple[str, object]]:
    """key -> (the identity allowed to call it, a valid request)."""
    hold = ExecuteRequest(times_s=(0.0, 0.2), q_rad=np.vstack([Q_WAIT, Q_WAIT]).astype(np.float32))
    obj = GraspObject(object_id="t", model_id="cylinder_r30_l150", T_base_object=Pose(position_m=(0.5, 0, 0.03)))
    keys: dict[str, tuple[str, object]] = {
        "sim/reset": ("cell", ResetRequest()), "sim/scan": ("cell", ScanRequest(viewpoints=("up",))),
        "sim/execute": ("cell", hold), "sim/render": ("cell", RenderRequest(width=64, height=48)),
        "sim/clear_stop": ("cell", ClearStopRequest(reason="fuzz")),
        "recognition/recognize": ("cell", RecognizeRequest(scans=[Scan(points=_CLOUD, origins=_CLOUD)],
                                                             model_ids=["cylinder_r30_l150"])),
        "grasp/plan": ("cell", GraspRequest(target_id="t", objects=[obj], cloud=_CLOUD)),
        "path/plan": ("cell", PathRequest(grasps=[PathGrasp(T_base_tcp=Pose(position_m=(0.5, 0, 0.2)))],
                                          q_current_rad=tuple(Q_WAIT), target_id="t", cloud=_CLOUD)),
        "cell/run": ("operator", RunRequest(session="fuzz", max_cycles=1)),
        "recorder/status": ("operator", StatusRequest()), "router/drain": ("recorder", StatusRequest()),
    }
    for s in SERVICES:
        if s != "router":
            keys[f"{s}/config"] = ("recorder", StatusRequest())
    return keys


def _wrong_values():
    return [None, "x", [], {}, 1e308 * 10, -1, True, [1, 2], {"shape": [1, 3], "data": "!!"}, "9" * 400]


def _malformed(valid: object, rng: random.Random) -> list[bytes]:
    out = [b"", b"{", b"null", b"[]", b"42", b'"text"', b"\xff\xfe\xfd", b"[" * 5000 + b"]" * 5000,
           b'{"request_id": 5}', b'{"stamp_ns": -1}', b'{"stamp_ns": NaN}', b'{"stamp_ns": 1e400}',
           b'{"bogus_field": 1}', json.dumps({"request_id": "x" * 1000}).encode()]
    out += [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(20)]
    doc = json.loads(valid.model_dump_json())
    for field in doc:
        for bad in _wrong_values():
            mutated = dict(doc)
            mutated[field] = bad
            text = json.dumps(mutated, allow_nan=True)
            if json.loads(text) != doc:
                out.append(text.encode())
    return out


def _is_valid(cls, payload: bytes) -> bool:
    try:
        cls.model_validate_json(payload)
        return True
    except ValueError:
        return False


@pytest.mark.slow
def test_every_rpc_key_answers_malformed_payloads_with_error_replies(tmp_path):
    spec = StackSpec(run_dir=tmp_path / "run", port=free_port(), namespace="fuzz" + uuid.uuid4().hex[:6],
                     session="fuzz", recordings=tmp_path / "rec")
    sup = Supervisor(spec.run_dir)
    sup.start(spec)
    buses: dict[str, Bus] = {}
    try:
        for ident in ("cell", "operator", "recorder"):
            buses[ident] = Bus(BusConfig.client(spec.router, namespace=spec.namespace,
                                                security_dir=spec.security_dir, identity=ident), f"fuzz-{ident}")
        buses["operator"].wait_alive(list(SERVICES), timeout_s=120)
        pids = {p.name: p.pid for p in sup.processes()}
        rng = random.Random(14)
        counts: dict[str, int] = {}
        for key, (ident, valid) in _valid().items():
            bus = buses[ident]
            n = 0
            for payload in _malformed(valid, rng):
                if _is_valid(type(valid), payload):  # a mutation that happens to be valid is no fuzz case
                    continue
                ok, body = bus.call_raw(key, payload, timeout_s=30)
                err = json.loads(body)
                assert not ok and err["kind"] in ("malformed", "invalid", "oversized"), (key, payload[:80], body)
                n += 1
            counts[key] = n
            ok, body = bus.call_raw(key, valid.model_dump_json().encode(), timeout_s=300,
                                    schema_name=f"binpick.{type(valid).__name__}")
            assert ok, (key, body[:300])  # a reply (ok=false with a reason is still an answer)
        assert all(n >= 20 for n in counts.values()), counts
        assert {p.name: p.pid for p in sup.processes()} == pids  # nothing crashed or restarted
        assert all(p.state == "RUNNING" for p in sup.processes())
    finally:
        for b in buses.values():
            b.close()
        sup.stop()
