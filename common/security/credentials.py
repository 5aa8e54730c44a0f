"""Credentials of a stack: one user name and password per identity, kept in a private directory.

Layout of a security directory (``<run dir>/security``, mode 0700; every file 0600):

- ``users.txt``: the router's dictionary (``user:password`` a line, Zenoh's ``usrpwd`` format);
- ``<identity>.json``: ``{"user", "password"}`` of one identity, read by that process only (a Docker deployment
  mounts each container's own file and nothing else);
- ``policy.json``: the grants (``common.security.policy``) the router renders into its access control;
- ``tls/``: the certificates of ``binpick up --tls`` (``common.security.tls``).

Generated at the first ``binpick up`` (or demo, run, bench), reused after, replaced by ``rotate``. Never
committed (``.binpick/`` is git-ignored) and never on a command line: processes get the directory and their
identity's name through the environment (``BINPICK_SECURITY_DIR``, ``BINPICK_IDENTITY``).
"""

from __future__ import annotations

import json
import secrets
from pathlib import Path
from typing import NamedTuple

from common.errors import ConfigError
from common.security.files import check_private, private_dir, write_private
from common.security.policy import Policy, stack_policy

__all__ = ["Credentials", "Identity", "ensure_credentials", "export_identity", "rotate_credentials"]


class Identity(NamedTuple):
    user: str
    password: str


class Credentials:
    """A security directory (see the module doc)."""

    def __init__(self, root: str | Path):
        self.root = Path(root).resolve()

    @property
    def users_file(self) -> Path:
        return self.root / "users.txt"

    @property
    def policy_file(self) -> Path:
        return self.root / "policy.json"

    @property
    def tls_dir(self) -> Path:
        return self.root / "tls"

    def identity_file(self, name: str) -> Path:
        return self.root / f"{name}.json"

    def exists(self) -> bool:
        return self.users_file.exists() and self.policy_file.exists()

    def check_private(self, path: Path) -> None:
        check_private(path)

    def policy(self) -> Policy:
        self.check_private(self.policy_file)
        try:
            return Policy.model_validate_json(self.policy_file.read_text())
        except ValueError as exc:
            raise ConfigError(f"'{self.policy_file}' is not a valid policy: {exc}") from exc

    def identity(self, name: str) -> Identity:
        """The user name and password of ``name``; ``ConfigError`` naming the file when it is missing."""
        path = self.identity_file(name)
        if not path.exists():
            known = sorted(p.stem for p in self.root.glob("*.json") if p.name != "policy.json")
            raise ConfigError(f"no credentials for identity '{name}' in {self.root} (have: "
                              f"{', '.join(known) or 'none'}); `binpick up` generates them")
        self.check_private(path)
        try:
            doc = json.loads(path.read_text())
            return Identity(str(doc["user"]), str(doc["password"]))
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"'{path}' is not a credentials file ({{\"user\", \"password\"}}): {exc}") from exc

    def _write(self, policy: Policy, keep: dict[str, Identity]) -> None:
        private_dir(self.root)
        ids = {n: keep.get(n) or Identity(n, secrets.token_urlsafe(24)) for n in policy.identities()}
        for n, ident in ids.items():
            write_private(self.identity_file(n), json.dumps(ident._asdict()).encode())
        write_private(self.users_file, "".join(f"{i.user}:{i.password}\n" for i in ids.values()).encode())
        write_private(self.policy_file, policy.model_dump_json(indent=2).encode())

    def _current(self) -> dict[str, Identity]:
        out = {}
        for p in self.root.glob("*.json"):
            if p.name != "policy.json":
                try:
                    out[p.stem] = self.identity(p.stem)
                except ConfigError:
                    pass
        return out


def ensure_credentials(root: str | Path, policy: Policy | None = None) -> Credentials:
    """The credentials in ``root``: reused when present (identities the policy adds are generated; the grants
    of the identities it names are brought up to date, their passwords kept), else generated. ``policy``
    defaults to the stack's (``stack_policy``)."""
    cred = Credentials(root)
    policy = policy or stack_policy()
    if cred.exists():
        have = cred.policy()
        new = {g.identity: g for g in policy.grants}
        merged = Policy(grants=tuple(new.get(g.identity, g) for g in have.grants)
                        + tuple(g for g in policy.grants if g.identity not in have.identities()))
        current = cred._current()
        if merged == have and set(have.identities()) <= set(current):
            return cred
        cred._write(merged, current)
        return cred
    cred._write(policy, {})
    return cred


def rotate_credentials(root: str | Path) -> Credentials:
    """New passwords for every identity (the same policy); the old ones stop working at the router's next
    start. TLS certificates, if present, are generated anew too."""
    cred = Credentials(root)
    if not cred.exists():
        raise ConfigError(f"no credentials in {cred.root} to rotate; `binpick up` generates them")
    cred._write(cred.policy(), {})
    if (cred.tls_dir / "ca.pem").exists():
        from common.security.tls import generate_tls

        generate_tls(cred.tls_dir, hosts=tuple(json.loads((cred.tls_dir / "hosts.json").read_text())))
    return cred


def export_identity(cred: Credentials, identity: str, out: str | Path) -> Credentials:
    """A security directory holding only what ``identity``'s process needs, for a deployment that gives each
    container its own (the CA certificate to trust; the router also gets the users file, the policy and its
    certificate and key). Another container's password is never in it."""
    dst = Credentials(private_dir(Path(out)))
    files = [cred.identity_file(identity)]
    if identity == "router":
        files += [cred.users_file, cred.policy_file]
    for f in files:
        check_private(f)
        write_private(dst.root / f.name, f.read_bytes())
    tls = ["ca.pem"] + (["router.pem", "router.key"] if identity == "router" else [])
    if (cred.tls_dir / "ca.pem").exists():
        private_dir(dst.tls_dir)
        for name in tls:
            write_private(dst.tls_dir / name, (cred.tls_dir / name).read_bytes())
    return dst
