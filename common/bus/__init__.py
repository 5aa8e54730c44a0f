"""The Zenoh bus: the only package that imports zenoh. ``session`` (``Bus``: typed RPC with taps, streams,
liveliness), ``zenoh_config`` (a session's configuration: loopback, credentials, access control, TLS), ``raw``
(``RawSession``: a bare session, for showing what the router lets through)."""

from common.bus.raw import RawSession
from common.bus.session import ALIVE_PREFIX, Bus, RawSample, schema_class
from common.bus.zenoh_config import inspect_zenoh_config, zenoh_config

__all__ = ["ALIVE_PREFIX", "Bus", "RawSample", "RawSession", "inspect_zenoh_config", "schema_class", "zenoh_config"]
