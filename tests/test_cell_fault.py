"""Fault test: a planning service killed with SIGKILL mid-session is restarted by the supervisor, the cell
waits for it and retries, the pile is still cleared, and the recording shows the gap."""

from __future__ import annotations

import json
import os
import signal
import threading
import uuid

import pytest

from common.bus import Bus
from common.bus_config import BusConfig
from common.messages.cell import CellEvent, RunReply, RunRequest
from common.recording import iter_messages
from common.supervisor import SERVICES, StackSpec, Supervisor
from conftest import free_port, wait_until


@pytest.mark.slow
@pytest.mark.parametrize("victim", ["recognition", "grasp", "path"])
def test_killed_service_is_restarted_and_the_pile_still_cleared(tmp_path, victim):
    spec = StackSpec(run_dir=tmp_path / "run", port=free_port(), namespace="fault" + uuid.uuid4().hex[:6],
                     services=tuple(SERVICES), session="fault", recordings=tmp_path / "rec")
    sup = Supervisor(spec.run_dir)
    sup.start(spec)
    killed: list[int] = []
    try:
        with Bus(BusConfig.client(spec.router, namespace=spec.namespace, security_dir=spec.security_dir,
                                  identity="operator"), "test") as bus:
            bus.wait_alive(list(spec.services), timeout_s=120)
            first_pick = threading.Event()

            def on_event(ev: CellEvent) -> None:
                if ev.kind == "pick_result" and ev.ok and not first_pick.is_set():
                    pid = sup.pid(victim)
                    os.kill(pid, signal.SIGKILL)  # a process this test started, by its PID
                    killed.append(pid)
                    first_pick.set()

            bus.subscribe("cell/event", CellEvent, on_event)
            reply = bus.call("cell/run", RunRequest(session="fault"), RunReply, timeout_s=600)
            assert killed, "the session ended before the first pick"
            assert wait_until(lambda: sup.pid(victim) not in (0, killed[0]), 30)  # restarted, a new process
    finally:
        sup.stop()
    assert reply.picked == 3 and reply.remaining_detected == 0, reply.stop_reason
    assert reply.contacts_non_target == 0
    mcap = next((tmp_path / "rec").glob("*_fault.mcap"))
    alive = [json.loads(m.data)["alive"] for m in iter_messages(mcap, topics=[f"binpick/alive/{victim}"])]
    assert alive[:3] == [True, False, True], alive  # the gap: gone, then back
