"""binpick up / down / status: the services under supervisord, checked by liveliness."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from common.bus_config import BusConfig
from common.parts.arguments import add_catalogue_arguments, catalogue_from_args
from common.supervisor import SERVICES, StackSpec, Supervisor, stack_info

__all__ = ["add_catalogue_arguments", "add_stack_arguments", "catalogue_from_args", "cmd_down", "cmd_status",
           "cmd_up", "spec_from_args", "status_json", "status_table", "wait_stack_alive"]

DEFAULT_RUN_DIR = Path(".binpick/run")


def add_stack_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run-dir", default=str(DEFAULT_RUN_DIR), help="supervisord config, socket and logs")
    p.add_argument("--port", type=int, default=7447, help="router port on 127.0.0.1")
    p.add_argument("--namespace", default="", help="key namespace for this stack")
    p.add_argument("--tls", action="store_true", help="the router on tls/127.0.0.1:<port> with certificates "
                   "generated into the run dir (when starting a stack; clients follow the running stack)")


def spec_from_args(args: argparse.Namespace, services: tuple[str, ...] | None = None,
                   session: str = "session") -> StackSpec:
    catalogue, models = None, None
    if hasattr(args, "catalogue"):
        _, catalogue, models = catalogue_from_args(args)
    return StackSpec(run_dir=Path(args.run_dir), port=args.port, namespace=args.namespace,
                     services=services or tuple(SERVICES), session=session,
                     recordings=Path(getattr(args, "recordings", "recordings")), catalogue=catalogue, models=models,
                     tls=bool(getattr(args, "tls", False)))


def bus_for(args: argparse.Namespace, identity: str = "readonly") -> BusConfig:
    """A client of the stack in ``args.run_dir`` as ``identity`` (``readonly`` for looking, ``operator`` for
    driving the cell), with the stack's credentials; TLS if the running stack was started with it."""
    tls = bool(getattr(args, "tls", False)) or bool(stack_info(args.run_dir).get("tls"))
    return BusConfig.client(f"{'tls' if tls else 'tcp'}/127.0.0.1:{args.port}", namespace=args.namespace,
                            security_dir=Path(args.run_dir) / "security", identity=identity)


def wait_stack_alive(bus, sup: Supervisor, names: tuple[str, ...], timeout_s: float, out=sys.stderr
                     ) -> list[str]:
    """Wait for every liveliness token, showing progress; explain which service failed and where its log is."""
    deadline = time.monotonic() + timeout_s
    shown: set[str] = set()
    while True:
        alive = set(bus.alive(timeout_s=0.5))
        for n in sorted(alive & set(names) - shown):
            print(f"  {n:<12} alive", file=out, flush=True)
            shown.add(n)
        missing = [n for n in names if n not in alive]
        if not missing and all(p.state == "RUNNING" for p in sup.processes() if p.name in names):
            return sorted(alive)
        if time.monotonic() > deadline:
            logs = ", ".join(str(sup.run_dir / "logs" / f"{n}.log") for n in missing)
            raise SystemExit(f"binpick: not alive after {timeout_s:g} s: {', '.join(missing)} (logs: {logs})")
        time.sleep(0.1)


def status_table(sup: Supervisor, alive: list[str]) -> str:
    rows = [f"{'service':<12} {'state':<10} {'pid':>7} {'uptime':>9}  alive"]
    for p in sup.processes():
        rows.append(f"{p.name:<12} {p.state:<10} {p.pid:>7} {p.uptime_s:>8.0f}s  "
                    f"{'yes' if p.name in alive else 'no'}")
    return "\n".join(rows)


def cmd_up(args: argparse.Namespace) -> int:
    from common.bus import Bus

    sup = Supervisor(args.run_dir)
    spec = spec_from_args(args, session=getattr(args, "session", "session"))
    print(f"starting {', '.join(spec.services)} under supervisord ({sup.run_dir})", file=sys.stderr)
    sup.start(spec)
    with Bus(bus_for(args), "cli") as bus:
        alive = wait_stack_alive(bus, sup, spec.services, args.timeout)
        print(status_table(sup, alive))
    return 0


def cmd_down(args: argparse.Namespace) -> int:
    sup = Supervisor(args.run_dir)
    if not sup.running():
        print(f"no stack running in {sup.run_dir}", file=sys.stderr)
        return 0
    sup.stop()
    print("stopped", file=sys.stderr)
    return 0


def status_json(sup: Supervisor, alive: list[str] | None) -> dict:
    """What ``binpick status --json`` prints: whether the stack runs, and each process with its liveliness."""
    if alive is None:
        return {"running": False, "run_dir": str(sup.run_dir), "services": []}
    return {"running": True, "run_dir": str(sup.run_dir),
            "services": [{"name": p.name, "state": p.state, "pid": p.pid, "uptime_s": p.uptime_s,
                          "alive": p.name in alive} for p in sup.processes()]}


def cmd_status(args: argparse.Namespace) -> int:
    from common.bus import Bus

    sup = Supervisor(args.run_dir)
    if not sup.running():
        if args.json:
            print(json.dumps(status_json(sup, None)))
        else:
            print(f"no stack running in {sup.run_dir}")
        return 1
    with Bus(bus_for(args), "cli") as bus:
        alive = bus.alive(timeout_s=1.0)
    print(json.dumps(status_json(sup, alive)) if args.json else status_table(sup, alive))
    return 0
