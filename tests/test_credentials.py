"""Credentials: generated private (0700 dir, 0600 files), reused, rotated; never on a command line; refused
when others can read them; git-ignored."""

from __future__ import annotations

import json
import os
import stat
import subprocess

import pytest

from common.errors import ConfigError
from common.security import Credentials, ensure_credentials, rotate_credentials, stack_policy
from common.supervisor import StackSpec, render_config
from conftest import REPO


def _mode(p) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def test_generated_private_reused_and_rotated(tmp_path):
    cred = ensure_credentials(tmp_path / "security")
    assert _mode(cred.root) == 0o700
    names = stack_policy().identities()
    assert set(names) >= {"router", "recorder", "sim", "recognition", "grasp", "path", "cell", "operator",
                          "readonly"}
    files = [cred.users_file, cred.policy_file, *(cred.identity_file(n) for n in names)]
    assert all(_mode(f) == 0o600 for f in files)
    first = {n: cred.identity(n).password for n in names}
    assert len(set(first.values())) == len(names) and all(len(p) >= 32 for p in first.values())
    users = dict(line.split(":", 1) for line in cred.users_file.read_text().splitlines())
    assert users == first
    again = ensure_credentials(tmp_path / "security")
    assert {n: again.identity(n).password for n in names} == first  # reused
    rotate_credentials(tmp_path / "security")
    rotated = {n: cred.identity(n).password for n in names}
    assert all(rotated[n] != first[n] for n in names)
    assert all(_mode(f) == 0o600 for f in files)


def test_a_secret_others_can_read_is_refused(tmp_path):
    cred = ensure_credentials(tmp_path / "security")
    os.chmod(cred.identity_file("cell"), 0o644)
    with pytest.raises(ConfigError, match="readable by others"):
        cred.identity("cell")
    with pytest.raises(ConfigError, match="no credentials for identity 'mallory'"):
        cred.identity("mallory")


def test_no_secret_on_any_command_line_only_the_directory_and_the_identity(tmp_path):
    spec = StackSpec(run_dir=tmp_path / "run")
    cred = ensure_credentials(spec.security_dir)
    conf = render_config(spec)
    for n in stack_policy().identities():
        assert cred.identity(n).password not in conf
    for line in conf.splitlines():
        if line.startswith("command="):
            assert "security" not in line and "password" not in line
        if line.startswith("environment="):
            assert "BINPICK_SECURITY_DIR=" in line and "BINPICK_IDENTITY=" in line


def test_the_run_directory_is_git_ignored():
    out = subprocess.run(["git", "check-ignore", "-q", ".binpick/run/security/cell.json"], cwd=REPO)
    assert out.returncode == 0


def test_the_policy_file_round_trips(tmp_path):
    cred = ensure_credentials(tmp_path / "security")
    assert Credentials(cred.root).policy() == stack_policy()
    assert json.loads(cred.identity_file("sim").read_text())["user"] == "sim"
