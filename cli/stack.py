"""binpick up / down / status: the services under supervisord, checked by liveliness."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from common.bus_config import BusConfig
from common.parts.arguments import add_catalogue_arguments, catalogue_from_args
from common.supervisor import SERVICES, StackSpec, Supervisor, stack_info, stack_programs

__all__ = ["add_catalogue_arguments", "add_fleet_arguments", "add_stack_arguments", "catalogue_from_args",
           "cmd_down", "cmd_status", "cmd_up", "spec_from_args", "status_json", "status_table", "wait_stack_alive"]

DEFAULT_RUN_DIR = Path(".binpick/run")


def add_stack_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run-dir", default=str(DEFAULT_RUN_DIR), help="supervisord config, socket and logs")
    p.add_argument("--port", type=int, default=7447, help="router port on 127.0.0.1")
    p.add_argument("--namespace", default="", help="key namespace for this stack")
    p.add_argument("--tls", action="store_true", help="the router on tls/127.0.0.1:<port> with certificates "
                   "generated into the run dir (when starting a stack; clients follow the running stack)")


def _count(name: str, most: int):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number from 1 to {most}, got '{text}'") from None
        if not 1 <= n <= most:
            raise argparse.ArgumentTypeError(f"{name} must be from 1 to {most}, got {n}")
        return n
    return parse


def add_fleet_arguments(p: argparse.ArgumentParser) -> None:
    """``--cells N --workers M``: a fleet on one bus (docs/ARCHITECTURE.md, "A fleet on one bus")."""
    p.add_argument("--cells", type=_count("--cells", 16), default=1, help="cells on the bus, each its own sim "
                   "and loop under cell0/, cell1/, ... (default 1: a single cell, today's keys)")
    p.add_argument("--workers", type=_count("--workers", 16), default=1, help="recognition, grasp and path "
                   "workers of each kind, shared by the cells, requests spread by load (default 1)")


def spec_from_args(args: argparse.Namespace, services: tuple[str, ...] | None = None,
                   session: str = "session") -> StackSpec:
    catalogue, models = None, None
    if hasattr(args, "catalogue"):
        _, catalogue, models = catalogue_from_args(args)
    return StackSpec(run_dir=Path(args.run_dir), port=args.port, namespace=args.namespace,
                     services=services or tuple(SERVICES), session=session,
                     recordings=Path(getattr(args, "recordings", "recordings")), catalogue=catalogue, models=models,
                     tls=bool(getattr(args, "tls", False)), cells=getattr(args, "cells", 1),
                     workers=getattr(args, "workers", 1))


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
        progs = _alive_names(sup)
        if not missing and all(p.state == "RUNNING" for p in sup.processes() if progs.get(p.name, p.name) in names):
            return sorted(alive)
        if time.monotonic() > deadline:
            by_alive = {a: p for p, a in progs.items()}
            logs = ", ".join(str(sup.run_dir / "logs" / f"{by_alive.get(n, n)}.log") for n in missing)
            raise SystemExit(f"binpick: not alive after {timeout_s:g} s: {', '.join(missing)} (logs: {logs})")
        time.sleep(0.1)


def _alive_names(sup: Supervisor) -> dict[str, str]:
    """Program name -> liveliness name (``cell0_sim`` -> ``cell0/sim``) of the stack in ``sup``'s run dir."""
    return dict(stack_info(sup.run_dir).get("programs") or {})


def status_table(sup: Supervisor, alive: list[str]) -> str:
    progs = _alive_names(sup)
    width = max([12, *(len(p) + 1 for p in progs)])
    rows = [f"{'service':<{width}} {'state':<10} {'pid':>7} {'uptime':>9}  alive"]
    for p in sup.processes():
        rows.append(f"{p.name:<{width}} {p.state:<10} {p.pid:>7} {p.uptime_s:>8.0f}s  "
                    f"{'yes' if progs.get(p.name, p.name) in alive else 'no'}")
    return "\n".join(rows)


def cmd_up(args: argparse.Namespace) -> int:
    from common.bus import Bus

    sup = Supervisor(args.run_dir)
    spec = spec_from_args(args, session=getattr(args, "session", "session"))
    programs = stack_programs(spec)
    print(f"starting {', '.join(p.name for p in programs)} under supervisord ({sup.run_dir})", file=sys.stderr)
    sup.start(spec)
    with Bus(bus_for(args), "cli") as bus:
        alive = wait_stack_alive(bus, sup, tuple(p.alive for p in programs), args.timeout)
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
    progs, info = _alive_names(sup), stack_info(sup.run_dir)
    return {"running": True, "run_dir": str(sup.run_dir), "cells": info.get("cells", 1),
            "workers": info.get("workers", 1),
            "services": [{"name": p.name, "state": p.state, "pid": p.pid, "uptime_s": p.uptime_s,
                          "liveliness": progs.get(p.name, p.name), "alive": progs.get(p.name, p.name) in alive}
                         for p in sup.processes()]}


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
