"""What a session is configured with (common.zenoh_settings, pure): loopback endpoints, multicast off, the
identity's credentials; for the router its users file and access control; a bare session's own settings."""

from __future__ import annotations

import json

import pytest

from common.bus_config import BusConfig
from common.errors import ConfigError
from common.zenoh_settings import raw_settings, session_settings


def test_a_client_connects_on_loopback_as_its_identity_with_multicast_off(security):
    s = dict(session_settings(BusConfig.client("tcp/127.0.0.1:7447", security_dir=security, identity="sim",
                                               namespace="cellA")))
    assert s["mode"] == '"client"' and s["scouting/multicast/enabled"] == "false"
    assert json.loads(s["connect/endpoints"]) == ["tcp/127.0.0.1:7447"] and json.loads(s["listen/endpoints"]) == []
    assert json.loads(s["namespace"]) == "cellA"
    assert json.loads(s["transport/auth/usrpwd"])["user"] == "sim" and "access_control" not in s
    assert "transport/link/tls" not in s


def test_the_router_gets_the_users_file_and_default_deny_access_control(security):
    s = dict(session_settings(BusConfig.router("tcp/127.0.0.1:7447", security_dir=security)))
    assert json.loads(s["transport/auth/usrpwd"])["dictionary_file"].startswith(str(security))
    acl = json.loads(s["access_control"])
    assert acl["enabled"] is True and acl["default_permission"] == "deny"


def test_endpoints_kept_from_a_file_are_checked_for_loopback(security):
    cfg = BusConfig.router("tcp/127.0.0.1:7447", security_dir=security, keep_file_endpoints=True)
    s = dict(session_settings(cfg, ["tcp/127.0.0.1:7448"]))
    assert "listen/endpoints" not in s  # the file's own
    with pytest.raises(ConfigError, match="not allowed"):
        session_settings(cfg, ["tcp/192.168.1.20:7447"])


def test_a_bare_session_is_loopback_with_the_credentials_it_is_given():
    s = dict(raw_settings("tcp/127.0.0.1:7447", user="intruder", password="x"))
    assert s["scouting/multicast/enabled"] == "false" and json.loads(s["connect/endpoints"]) == ["tcp/127.0.0.1:7447"]
    assert json.loads(s["transport/auth/usrpwd"]) == {"user": "intruder", "password": "x"}
    assert "transport/auth/usrpwd" not in dict(raw_settings("tcp/127.0.0.1:7447"))
    with pytest.raises(ConfigError):
        raw_settings("tcp/10.0.0.5:7447")
