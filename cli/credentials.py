"""``binpick credentials rotate|show|tls``: the stack's credentials in ``<run dir>/security``.

``rotate`` gives every identity a new password (and the router a new certificate authority and certificate, if
the stack has TLS); a running stack keeps the old ones until it restarts, so it refuses while one runs.
``show`` lists the identities, their files and modes (never the passwords). ``tls --host NAME ...`` makes
certificates for a deployment's router names; ``deploy --host NAME ... [--out DIR]`` also writes one directory
per identity with only its own secrets, for a deployment's containers (docs/SECURITY.md).
"""

from __future__ import annotations

import argparse
import stat
from pathlib import Path

from cli.stack import DEFAULT_RUN_DIR
from common.errors import BinpickError
from common.security import Credentials, ensure_credentials, rotate_credentials
from common.security.credentials import export_identity
from common.security.tls import DEFAULT_TLS_HOSTS, generate_tls
from common.supervisor import Supervisor

__all__ = ["add_credentials_parser", "cmd_credentials"]


def add_credentials_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("credentials", help="the stack's credentials: rotate, show, TLS certificates")
    p.add_argument("action", choices=("rotate", "show", "tls", "deploy"))
    p.add_argument("--run-dir", default=str(DEFAULT_RUN_DIR), help="the stack's run directory")
    p.add_argument("--host", action="append", default=[], help="with tls or deploy: a name or address of the "
                   f"router (repeat; default {' '.join(DEFAULT_TLS_HOSTS)})")
    p.add_argument("--out", help="with deploy: a directory per identity, each with only its own secrets "
                   "(default <run dir>/deploy; docker/compose.yaml mounts ../.binpick/deploy/<service>)")
    p.set_defaults(func=cmd_credentials)


def cmd_credentials(args: argparse.Namespace) -> int:
    root = Path(args.run_dir) / "security"
    if args.action == "show":
        cred = Credentials(root)
        if not cred.exists():
            raise BinpickError(f"no credentials in {root}; `binpick up` generates them")
        print(f"credentials in {cred.root}")
        for g in cred.policy().grants:
            f = cred.identity_file(g.identity)
            mode = stat.filemode(f.stat().st_mode) if f.exists() else "missing"
            print(f"  {g.identity:<12} {mode}  {f}")
        return 0
    if Supervisor(args.run_dir).running():
        raise BinpickError(f"a stack is running in {args.run_dir}; it keeps the old credentials until it "
                           "restarts: `binpick down` first")
    if args.action == "rotate":
        cred = rotate_credentials(root)
        print(f"new passwords for {', '.join(cred.policy().identities())} in {cred.root}"
              + (" and a new TLS certificate authority" if (cred.tls_dir / "ca.pem").exists() else ""))
        return 0
    cred = ensure_credentials(root)
    hosts = tuple(args.host) or DEFAULT_TLS_HOSTS
    if args.action == "deploy":
        generate_tls(cred.tls_dir, hosts)
        out = Path(args.out or Path(args.run_dir).parent / "deploy")
        for name in cred.policy().identities():
            export_identity(cred, name, out / name)
        print(f"one directory per identity in {out} (mount each into its own container), TLS for "
              f"{', '.join(hosts)}")
        return 0
    files = generate_tls(cred.tls_dir, hosts)
    print(f"TLS: {files.ca} (trust this), {files.cert} and {files.key} for {', '.join(args.host or DEFAULT_TLS_HOSTS)}")
    return 0
