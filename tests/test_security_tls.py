"""`binpick up --tls`: the router on tls/127.0.0.1 with generated certificates; clients of the stack follow it;
a plain TCP client, or one that trusts another CA, cannot join. `binpick credentials rotate` refuses while the
stack runs and, after `down`, the old passwords no longer open a session."""

from __future__ import annotations

import subprocess
import sys

import pytest

from common.bus import Bus, RawSession
from common.bus_config import BusConfig
from common.errors import BusError
from common.messages.sim import ScanReply, ScanRequest
from common.security import Credentials
from common.security.tls import generate_tls, tls_files
from conftest import REPO, free_port


def _binpick(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.slow
def test_tls_stack_on_loopback_and_credential_rotation(tmp_path):
    port = free_port()
    common = ["--run-dir", str(tmp_path / "run"), "--port", str(port), "--namespace", "tlstest"]
    up = _binpick("up", "--tls", *common, "--recordings", str(tmp_path / "rec"))
    cred = Credentials(tmp_path / "run" / "security")
    try:
        assert up.returncode == 0, up.stderr
        st = _binpick("status", *common)  # no --tls: the client follows the running stack
        assert st.returncode == 0 and st.stdout.count("yes") == 7, st.stdout + st.stderr
        ep = f"tls/127.0.0.1:{port}"
        with Bus(BusConfig.client(ep, namespace="tlstest", security_dir=cred.root, identity="cell"), "t") as bus:
            assert bus.call("sim/scan", ScanRequest(viewpoints=("up",)), ScanReply, 60).ok
        pw = cred.identity("cell").password
        with pytest.raises(BusError, match="cannot open"):  # plain TCP to the TLS port
            RawSession(f"tcp/127.0.0.1:{port}", "tlstest", "cell", pw)
        other = generate_tls(tmp_path / "other-ca")
        with pytest.raises(BusError, match="cannot open"):  # a router certificate this CA did not sign
            RawSession(ep, "tlstest", "cell", pw, ca_file=str(other.ca))
        with RawSession(ep, "tlstest", "readonly", cred.identity("readonly").password,
                        ca_file=str(tls_files(cred.tls_dir).ca)) as ro:
            assert "sim" in ro.alive()
        busy = _binpick("credentials", "rotate", "--run-dir", str(tmp_path / "run"))
        assert busy.returncode != 0 and "binpick down" in busy.stderr and "Traceback" not in busy.stderr
    finally:
        down = _binpick("down", *common)
    assert down.returncode == 0
    old_ca = tls_files(cred.tls_dir).ca.read_bytes()
    rot = _binpick("credentials", "rotate", "--run-dir", str(tmp_path / "run"))
    assert rot.returncode == 0, rot.stderr
    assert cred.identity("cell").password != pw and tls_files(cred.tls_dir).ca.read_bytes() != old_ca
    show = _binpick("credentials", "show", "--run-dir", str(tmp_path / "run"))
    assert show.returncode == 0 and "-rw-------" in show.stdout and cred.identity("cell").password not in show.stdout
    router = Bus(BusConfig.router(f"tcp/127.0.0.1:{port}", security_dir=cred.root, namespace="tlstest"), "router")
    try:
        with pytest.raises(BusError, match="cannot open"):
            RawSession(f"tcp/127.0.0.1:{port}", "tlstest", "cell", pw)  # the old password
        with RawSession(f"tcp/127.0.0.1:{port}", "tlstest", "cell", cred.identity("cell").password) as s:
            assert s is not None
    finally:
        router.close()
