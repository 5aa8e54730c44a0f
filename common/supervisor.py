"""The process supervisor: supervisord (package ``supervisor``) runs one program per service with autorestart
and per-service logs in a run directory. This module writes its config and talks to it over its XML-RPC unix
socket; it does not manage processes itself."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
import xmlrpc.client
from pathlib import Path
from typing import NamedTuple

from supervisor.xmlrpc import SupervisorTransport

from common.errors import BinpickError

__all__ = ["CATALOGUE_FIELD", "SERVICES", "ProcessInfo", "Program", "StackSpec", "Supervisor", "prepare_security",
           "stack_info", "stack_programs"]

# name -> python module. Order is start order (supervisord priority).
SERVICES: dict[str, str] = {
    "router": "services.router",
    "recorder": "services.recorder",
    "sim": "sim",
    "recognition": "services.recognition",
    "grasp": "services.grasp",
    "path": "services.path",
    "cell": "services.cell",
}


# the config field each service reads its parts catalogue from
CATALOGUE_FIELD = {"sim": "catalogue", "recognition": "catalogue_path", "grasp": "catalogue",
                   "path": "catalogue_file", "cell": "catalogue", "recorder": "catalogue"}


class StackSpec(NamedTuple):
    run_dir: Path
    port: int = 7447
    namespace: str = ""
    services: tuple[str, ...] = tuple(SERVICES)
    session: str = "session"
    recordings: Path = Path("recordings")
    configs: dict[str, dict] | None = None  # per-service config overrides (JSON-able)
    tls: bool = False  # the router listens on tls/127.0.0.1:<port> with the run dir's certificates
    catalogue: Path | None = None  # the parts catalogue every service reads (absolute; None: built in)
    models: tuple[str, ...] | None = None  # the parts the cell looks for (None: its configured ones)
    cells: int = 1  # cells on the bus, each its own sim and loop (keys cell0/..., cell1/... when more than one)
    workers: int = 1  # recognition, grasp and path workers of each kind, shared by the cells

    @property
    def fleet(self) -> bool:
        """More than one cell or pooled workers: the programs of ``stack_programs`` with fleet names."""
        return self.cells > 1 or self.workers > 1

    @property
    def cell_names(self) -> tuple[str, ...]:
        """The cells' key scopes: none for a single cell (today's keys), ``cell0`` ... for several."""
        return tuple(f"cell{i}" for i in range(self.cells)) if self.cells > 1 else ()

    @property
    def router(self) -> str:
        return f"{'tls' if self.tls else 'tcp'}/127.0.0.1:{self.port}"

    @property
    def security_dir(self) -> Path:
        """The stack's credentials (``common.security.credentials``), generated at the first start."""
        return Path(self.run_dir) / "security"


class Program(NamedTuple):
    """One supervised process: its program name, the service it runs, who it is and its place in a fleet."""

    name: str  # supervisord's program name (cell0_sim, recognition_w1)
    service: str  # the key of SERVICES
    identity: str
    alive: str  # its liveliness name (cell0/sim, recognition/w1)
    env: dict[str, str]


_POOLED = ("recognition", "grasp", "path")


def stack_programs(spec: StackSpec) -> list[Program]:
    """The programs of ``spec`` in start order: one per service for a single cell; for a fleet the router and
    recorder, ``workers`` of each planner kind, then each cell's sim and loop."""
    wanted = [n for n in SERVICES if n in spec.services]
    if not spec.fleet:
        return [Program(n, n, n, n, {}) for n in wanted]
    out = [Program(n, n, n, n, {}) for n in wanted if n in ("router", "recorder")]
    for kind in (n for n in wanted if n in _POOLED):
        out += [Program(f"{kind}_w{i}", kind, kind, f"{kind}/w{i}", {"BINPICK_WORKER": f"w{i}"})
                for i in range(spec.workers)]
    for cell in spec.cell_names or ("",):
        for kind in (n for n in wanted if n in ("sim", "cell")):
            env = {"BINPICK_CELL": cell} if cell else {}
            if kind == "cell":
                env["BINPICK_POOL"] = "1"
            ident = (cell if kind == "cell" else f"{cell}_sim") if cell else kind
            out.append(Program(f"{cell}_{kind}" if cell else kind, kind, ident,
                               f"{cell}/{kind}" if cell else kind, env))
    return out


def _value(s: object, expansions: int = 1) -> str:
    """A config value supervisord reads back as ``s``: it expands ``%(name)s`` in values when it reads them,
    and ``stdout_logfile`` a second time, so a literal % is doubled once per expansion (``environment`` is
    expanded once: a security directory under 'my runs, 5%' reached the router as '5%%')."""
    return str(s).replace("%", "%" * 2 ** expansions)


def _command(args: list[str]) -> str:
    """A command line supervisord splits back into ``args`` (shell quoting: paths with spaces stay whole)."""
    return _value(" ".join(shlex.quote(str(a)) for a in args))


def _environment(env: dict[str, str]) -> str:
    """KEY="value",... as supervisord parses it (quotes keep spaces and commas in a value)."""
    bad = {k: v for k, v in env.items() if '"' in str(v)}
    if bad:
        raise BinpickError(f"environment values cannot hold a double quote in a supervisord config: {bad}")
    return ",".join(f'{k}="{_value(v)}"' for k, v in env.items())


class ProcessInfo(NamedTuple):
    name: str
    state: str
    pid: int
    uptime_s: float
    exit_status: int


def _program(spec: StackSpec, prog: Program, priority: int) -> str:
    name = prog.service
    module = SERVICES[name]
    args = [sys.executable, "-m", module]
    if name == "router":
        args += ["--listen", spec.router]
    cfg = dict((spec.configs or {}).get(name, {}))
    if spec.catalogue is not None and name in CATALOGUE_FIELD:  # one catalogue for every service
        cfg.setdefault(CATALOGUE_FIELD[name], str(Path(spec.catalogue).resolve()))
    if spec.models and name == "cell":
        cfg.setdefault("model_ids", list(spec.models))
    if name == "recorder":
        cfg.setdefault("output_dir", str(Path(spec.recordings).resolve()))
        cfg.setdefault("session", spec.session)
    if cfg:
        path = spec.run_dir / f"{prog.name}.json"
        path.write_text(json.dumps(cfg, indent=2))
        args += ["--config", str(path)]
    # who each process is and where its credentials are: in the environment, never on the command line
    env = {"BINPICK_ROUTER": spec.router, "BINPICK_NAMESPACE": spec.namespace,
           "BINPICK_SECURITY_DIR": str(spec.security_dir.resolve()), "BINPICK_IDENTITY": prog.identity,
           "BINPICK_AWAIT_RECORDER_S": "30" if "recorder" in spec.services and name != "recorder" else "0",
           "PYTHONUNBUFFERED": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **prog.env}
    logs = spec.run_dir / "logs"
    name = prog.name
    return "\n".join([
        f"[program:{name}]",
        f"command={_command(args)}",
        f"directory={_value(Path.cwd())}",
        f"priority={priority}",
        "autostart=true",
        "autorestart=true",
        "startsecs=1",
        "startretries=10",
        "stopsignal=TERM",
        "stopwaitsecs=15",
        "stopasgroup=true",
        "killasgroup=true",
        f"stdout_logfile={_value(logs / (name + '.log'), 2)}",
        "redirect_stderr=true",
        "stdout_logfile_maxbytes=20MB",
        f"environment={_environment(env)}",
        "",
    ])


def render_config(spec: StackSpec) -> str:
    sock = spec.run_dir / "supervisor.sock"
    head = "\n".join([
        "; generated by binpick up; edit StackSpec, not this file",
        "[unix_http_server]",
        f"file={_value(sock)}",
        "chmod=0700",
        "[supervisord]",
        f"logfile={_value(spec.run_dir / 'supervisord.log')}",
        f"pidfile={_value(spec.run_dir / 'supervisord.pid')}",
        f"childlogdir={_value(spec.run_dir / 'logs')}",
        "nodaemon=false",
        "minfds=1024",
        "[rpcinterface:supervisor]",
        "supervisor.rpcinterface_factory = supervisor.rpcinterface:make_main_rpcinterface",
        "[supervisorctl]",
        f"serverurl=unix://{_value(sock)}",
        "",
    ])
    unknown = [s for s in spec.services if s not in SERVICES]
    if unknown:
        raise BinpickError(f"unknown service(s) {unknown}; known: {', '.join(SERVICES)}")
    body = [_program(spec, p, 10 * (i + 1)) for i, p in enumerate(stack_programs(spec))]
    return head + "\n" + "\n".join(body)


def prepare_security(spec: StackSpec) -> None:
    """Credentials for every identity (generated at the first start, reused after) and, for a TLS stack,
    certificates for 127.0.0.1 and localhost (generated once, reused after)."""
    from common.security import ensure_credentials, stack_policy
    from common.security.tls import generate_tls, tls_files

    cred = ensure_credentials(spec.security_dir, stack_policy(spec.cell_names))
    if spec.tls and not tls_files(cred.tls_dir).cert.exists():
        generate_tls(cred.tls_dir)


def stack_info(run_dir: str | Path) -> dict:
    """What the stack in ``run_dir`` was started with (port, namespace, tls, router); {} if never started."""
    path = Path(run_dir) / "stack.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


class Supervisor:
    """Start, query and stop the supervisord of one run directory."""

    def __init__(self, run_dir: str | Path):
        self.run_dir = Path(run_dir).resolve()
        self.conf = self.run_dir / "supervisord.conf"
        self.sock = self.run_dir / "supervisor.sock"

    def _rpc(self):
        return xmlrpc.client.ServerProxy("http://127.0.0.1", transport=SupervisorTransport(
            None, None, f"unix://{self.sock}")).supervisor

    def running(self) -> bool:
        if not self.sock.exists():
            return False
        try:
            return self._rpc().getState()["statename"] == "RUNNING"
        except (OSError, xmlrpc.client.Error):
            return False

    def start(self, spec: StackSpec, timeout_s: float = 20.0) -> None:
        if self.running():
            raise BinpickError(f"a stack is already running in {self.run_dir}; `binpick down` first")
        self.run_dir.mkdir(parents=True, exist_ok=True, mode=0o700)
        os.chmod(self.run_dir, 0o700)  # logs, socket and credentials: the owner's only
        (self.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        spec = spec._replace(run_dir=self.run_dir)
        prepare_security(spec)
        (self.run_dir / "stack.json").write_text(json.dumps(
            {"port": spec.port, "namespace": spec.namespace, "tls": spec.tls, "router": spec.router,
             "cells": spec.cells, "workers": spec.workers,
             "programs": {p.name: p.alive for p in stack_programs(spec)}}))
        self.conf.write_text(render_config(spec))
        exe = Path(sys.executable).with_name("supervisord")
        cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "supervisor.supervisord"]
        subprocess.run([*cmd, "-c", str(self.conf)], check=True, timeout=timeout_s)
        deadline = time.monotonic() + timeout_s
        while not self.running():
            if time.monotonic() > deadline:
                raise BinpickError(f"supervisord did not come up; see {self.run_dir / 'supervisord.log'}")
            time.sleep(0.05)

    def processes(self) -> list[ProcessInfo]:
        out = []
        for p in self._rpc().getAllProcessInfo():
            up = (p["now"] - p["start"]) if p["statename"] == "RUNNING" else 0.0
            out.append(ProcessInfo(p["name"], p["statename"], p["pid"], float(up), p["exitstatus"]))
        return out

    def pid(self, name: str) -> int:
        return int(self._rpc().getProcessInfo(name)["pid"])

    def restart(self, name: str) -> None:
        rpc = self._rpc()
        rpc.stopProcess(name, True)
        rpc.startProcess(name, True)

    def _stop_in_order(self, rpc, timeout_s: float) -> None:
        """Lossless: the services first (together), then the recorder once they are gone (it drains what they
        published and records their liveliness ending, then finishes its file), the router last."""
        names = [p["name"] for p in rpc.getAllProcessInfo()]
        last = [n for n in ("recorder", "router") if n in names]
        first = [n for n in names if n not in last]
        for n in first:
            try:
                rpc.stopProcess(n, False)
            except xmlrpc.client.Fault:  # not running
                pass
        deadline = time.monotonic() + timeout_s
        while any(rpc.getProcessInfo(n)["statename"] in ("RUNNING", "STARTING", "STOPPING", "BACKOFF")
                  for n in first) and time.monotonic() < deadline:
            time.sleep(0.05)
        for n in last:
            try:
                rpc.stopProcess(n, True)
            except xmlrpc.client.Fault:
                pass

    def stop(self, timeout_s: float = 30.0) -> None:
        """Stop every program (SIGTERM) in order, services before the recorder before the router, so the
        recording holds everything they published; then supervisord itself."""
        if not self.running():
            return
        pid_file = self.run_dir / "supervisord.pid"
        pid = int(pid_file.read_text()) if pid_file.exists() else 0
        rpc = self._rpc()
        try:
            self._stop_in_order(rpc, timeout_s)
        except xmlrpc.client.Fault:
            pass
        try:
            rpc.shutdown()
        except (OSError, xmlrpc.client.Error):
            pass
        deadline = time.monotonic() + timeout_s
        while pid and _pid_alive(pid):
            if time.monotonic() > deadline:
                raise BinpickError(f"supervisord (pid {pid}) did not stop within {timeout_s:g} s")
            time.sleep(0.05)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie child of ours counts as gone
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False
