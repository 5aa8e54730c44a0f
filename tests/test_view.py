"""The Rerun conversion: messages become entities on the recorded timeline."""

from __future__ import annotations

from common.messages import wire_name
from common.messages.infra import ErrorReply, LivelinessChange, LogRecord
from common.view import convert, rrd_entities
from services.recorder.writer import McapSessionWriter


def test_infra_messages_become_entities(tmp_path):
    path = tmp_path / "v.mcap"
    with McapSessionWriter(path) as w:
        for m, key in [(LogRecord(service="sim", level="INFO", logger="x", message="hi", pid=1), "binpick/log/sim"),
                       (LivelinessChange(service="sim", alive=False), "binpick/alive/sim"),
                       (ErrorReply(key="binpick/sim/scan", kind="invalid", error="bad"), "binpick/tap/sim/scan/error")]:
            w.put(key, wire_name(type(m)), m.model_dump_json().encode())
    st = convert(path)
    assert st.path.endswith("v.rrd") and sum(st.drawn.values()) == 3 and not st.failed
    ents = rrd_entities(st.path)
    assert {"/logs/sim", "/logs/liveliness", "/logs/errors", "/status/alive/sim"} <= ents
