"""Contract of binpick/recognition/recognize over the real Zenoh bus and the in-memory bus."""

import json
import threading
from pathlib import Path

import numpy as np
import pytest

from common.bus_memory import MemoryBus
from common.errors import RemoteError
from common.messages.recognition import RecognizeReply, RecognizeRequest, Scan
from conftest import wait_until
from services.recognition.config import RecognitionConfig
from services.recognition.service import KEY, register

SCENE = Path(__file__).resolve().parents[2] / "shared" / "bench" / "recognition" / "paper_s2mm_90000.npz"


@pytest.fixture(params=["zenoh", "memory"])
def rec_bus(request):
    """(client bus, server bus) with recognition registered on the server."""
    if request.param == "memory":
        hub: dict = {}
        server, client = MemoryBus(hub, "recognition"), MemoryBus(hub, "client")
    else:
        make_bus = request.getfixturevalue("make_bus")
        server, client = make_bus("recognition"), make_bus("client")
    register(server, RecognitionConfig())
    server.announce("recognition")
    client.wait_alive(["recognition"], timeout_s=10)
    return client, server


def test_contract_reply_errors_expected_failures_and_taps(rec_bus):
    if not SCENE.exists():
        pytest.skip(f"shared bench scene {SCENE} not present")
    client, _ = rec_bus
    seen: set[tuple[str, str]] = set()
    lock = threading.Lock()

    def on(sample):
        with lock:
            seen.add((sample.key, sample.schema))

    client.subscribe_raw("binpick/tap/**", on)
    d = np.load(SCENE)
    req = RecognizeRequest(scans=[Scan(points=d["points"], origins=d["origins"])], model_ids=["cylinder"],
                           models=json.loads(str(d["models"])))
    rep = client.call(KEY, req, RecognizeReply, timeout_s=60)
    assert isinstance(rep, RecognizeReply) and rep.ok and rep.request_id == req.request_id
    assert len(rep.detections) == 3 and rep.detections[0].T_base_object.position_m[2] > 0.07
    with pytest.raises(RemoteError):  # malformed payload: an error reply, not a crash
        _raw(client, b"{\"scans\": 3}")
    bad = client.call(KEY, RecognizeRequest(scans=[Scan(points=np.zeros((0, 3)), origins=np.zeros((0, 3)))],
                                            model_ids=["teapot"]), RecognizeReply, timeout_s=30)
    assert not bad.ok and "teapot" in bad.reason
    again = client.call(KEY, req, RecognizeReply, timeout_s=60)  # still serving
    assert again.ok and len(again.detections) == 3
    expected = {("binpick/tap/recognition/recognize/request", "binpick.RecognizeRequest"),
                ("binpick/tap/recognition/recognize/reply", "binpick.RecognizeReply"),
                ("binpick/tap/recognition/recognize/error", "binpick.ErrorReply")}
    assert wait_until(lambda: expected <= seen, 10), seen


def _raw(client, payload: bytes):
    from common.rpc import decode_reply, full_key

    ok, body = client.call_raw(KEY, payload, timeout_s=30)
    return decode_reply(full_key(KEY), ok, body, RecognizeReply)
