"""``python tests/fleet_worker.py ENDPOINT NAMESPACE SECURITY_DIR WORKER HOLD_S``: a pooled grasp worker in a
process of its own (so a test can kill it mid-request): it serves ``grasp/probe`` as worker WORKER, answering
each request with its name after HOLD_S seconds, and prints ``ready`` once announced. Used by
tests/test_fleet_pool.py."""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common.bus import Bus
from common.bus_config import BusConfig
from common.fleet_bus import FleetBus
from common.messages.base import Reply
from common.messages.infra import StatusRequest


def main(endpoint: str, namespace: str, security: str, worker: str, hold_s: str) -> None:
    cfg = BusConfig.client(endpoint, namespace=namespace, security_dir=Path(security), identity="grasp")
    with Bus(cfg, f"grasp/{worker}") as bus:
        fleet = FleetBus(bus, worker=worker)

        def handle(_req: StatusRequest) -> Reply:
            time.sleep(float(hold_s))
            return Reply(reason=worker)

        fleet.serve("grasp/probe", StatusRequest, handle)
        bus.announce(f"grasp/{worker}")
        print("ready", flush=True)
        sys.stdin.read()  # until the test closes our stdin or kills us


if __name__ == "__main__":
    main(*sys.argv[1:6])
