"""Every message's JSON schema is snapshotted, so a wire change is a visible diff.

After an intended change: ``BINPICK_UPDATE_SNAPSHOTS=1 .venv/bin/python -m pytest tests/test_schema_snapshots.py``
and commit the changed files under tests/schemas/.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from common.messages import REGISTRY as _ALL

# models registered by tests or plugins are not part of the wire contract
REGISTRY = {k: v for k, v in _ALL.items() if v.__module__.startswith("common.messages")}

SNAPSHOTS = Path(__file__).parent / "schemas"
UPDATE = os.environ.get("BINPICK_UPDATE_SNAPSHOTS") == "1"


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_schema_matches_snapshot(name):
    schema = json.dumps(REGISTRY[name].model_json_schema(), indent=2, sort_keys=True) + "\n"
    path = SNAPSHOTS / f"{name}.json"
    if UPDATE:
        SNAPSHOTS.mkdir(exist_ok=True)
        path.write_text(schema)
    assert path.exists(), f"no snapshot for {name}: run with BINPICK_UPDATE_SNAPSHOTS=1 and commit {path}"
    assert path.read_text() == schema, f"the wire schema of {name} changed; if intended, update the snapshot"


def test_no_stale_snapshots():
    stale = sorted(p.stem for p in SNAPSHOTS.glob("*.json") if p.stem not in REGISTRY)
    if UPDATE:
        for s in stale:
            (SNAPSHOTS / f"{s}.json").unlink()
        stale = []
    assert not stale, f"snapshots of messages that no longer exist: {stale}"


def test_arrays_are_standard_base64_not_float_lists():
    from common.messages.base import Float32Array, Message

    class M(Message):
        a: Float32Array(3)

    field = M.model_json_schema()["properties"]["a"]
    assert field["properties"]["data"]["contentEncoding"] == "base64"
    assert "format" not in field["properties"]["data"]  # not base64url
