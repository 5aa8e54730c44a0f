"""``python tests/flood.py ENDPOINT NAMESPACE SECURITY_DIR IDENTITY KEY N``: send N queries on KEY at once as
IDENTITY (a flooding client, in a process of its own as an attacker's would be), print one JSON line of
counts by reply kind. Used by tests/test_backpressure.py."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common.bus import RawSession
from common.security import Credentials


def main(endpoint: str, namespace: str, security: str, identity: str, key: str, n: str) -> None:
    cred = Credentials(security).identity(identity)
    with RawSession(endpoint, namespace, cred.user, cred.password) as s:
        t0 = time.perf_counter()
        replies = s.flood(key, b'{"scene": null}', int(n), timeout_s=120)
        kinds: dict[str, int] = {}
        for r in replies:
            kind = "none" if not r else "reply" if r[0][0] else json.loads(r[0][1]).get("kind", "?")
            kinds[kind] = kinds.get(kind, 0) + 1
        print(json.dumps({"kinds": kinds, "seconds": time.perf_counter() - t0}), flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:7])
