"""Contract of binpick/recognition/recognize over the real Zenoh bus and the in-memory bus."""

import json
import threading

import numpy as np
import pytest

from common.bus_memory import MemoryBus
from common.errors import RemoteError
from common.messages.recognition import RecognizeReply, RecognizeRequest, Scan
from conftest import wait_until
from services.recognition.config import PreprocessConfig, RecognitionConfig
from services.recognition.service import KEY, register


@pytest.fixture(params=["zenoh", "memory"])
def rec_bus(request):
    """(client bus, server bus) with recognition registered on the server."""
    if request.param == "memory":
        hub: dict = {}
        server, client = MemoryBus(hub, "recognition"), MemoryBus(hub, "client")
    else:
        make_bus = request.getfixturevalue("make_bus")
        server, client = make_bus("recognition"), make_bus("operator")  # calls recognition and reads the taps
    register(server, RecognitionConfig())
    server.announce("recognition")
    client.wait_alive(["recognition"], timeout_s=10)
    return client, server


def test_contract_reply_errors_expected_failures_and_taps(rec_bus, scan_set):
    client, _ = rec_bus
    seen: set[tuple[str, str]] = set()
    lock = threading.Lock()

    def on(sample):
        with lock:
            seen.add((sample.key, sample.schema))

    client.subscribe_raw("binpick/tap/**", on)
    d = np.load(scan_set("paper", 90000, 2))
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


@pytest.mark.parametrize("transport", ["zenoh", "memory"])
def test_bad_clouds_get_reasons_and_the_service_keeps_serving(transport, request):
    """Over the bus: an empty cloud, NaN and infinite points, an unknown model id and a cloud over the size
    limit each get ok=false naming the problem; a valid request after them is served."""
    if transport == "memory":
        hub: dict = {}
        server, client = MemoryBus(hub, "recognition"), MemoryBus(hub, "client")
    else:
        make_bus = request.getfixturevalue("make_bus")
        server, client = make_bus("recognition"), make_bus("cell")
    register(server, RecognitionConfig(preprocess=PreprocessConfig(max_points=2000)))
    server.announce("recognition")
    client.wait_alive(["recognition"], timeout_s=10)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.1, 0.1, (1500, 3)).astype(np.float32)
    org = np.tile(np.float32([0, 0, 0.6]), (1500, 1))

    def ask(p, o, ids=("cylinder_r30_l150",)):
        return client.call(KEY, RecognizeRequest(scans=[Scan(points=p, origins=o)], model_ids=list(ids)),
                           RecognizeReply, timeout_s=60)

    nan, inf = pts.copy(), org.copy()
    nan[5, 2], inf[9, 0] = np.nan, np.inf
    big = rng.uniform(-0.1, 0.1, (2500, 3)).astype(np.float32)
    cases = {"empty": ask(pts[:0], org[:0]), "no_such_model": ask(pts, org, ["no_such_model"]),
             "limit": ask(big, np.tile(np.float32([0, 0, 0.6]), (2500, 1)))}
    for word, rep in cases.items():
        assert not rep.ok and word in rep.reason, (word, rep.reason)
    # non-finite numbers never reach the service's code: the schema refuses them, naming the field
    for p, o, field in ((nan, org, "scans.0.points"), (pts, inf, "scans.0.origins")):
        bad = RecognizeRequest.model_construct(scans=[Scan.model_construct(points=p, origins=o)],
                                               model_ids=["cylinder_r30_l150"])
        ok, body = client.call_raw(KEY, bad.model_dump_json().encode(), timeout_s=30)
        assert not ok and field in body.decode() and "non-finite" in body.decode(), body[:300]
    # a lying cylinder's seen surface: served, and found
    from common.parts import CylinderModel

    q, n = CylinderModel(0.03, 0.15).sample_surface(0.003, 0)
    R = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # axis along base x
    q, n = q @ R.T + [0.5, 0.0, 0.03], n @ R.T
    seen = np.einsum("ij,ij->i", n, [0.5, 0.0, 0.6] - q) > 0
    q = (q[seen] + rng.normal(0, 0.001, (seen.sum(), 3))).astype(np.float32)
    ok = ask(q, np.tile(np.float32([0.5, 0, 0.6]), (len(q), 1)))
    assert ok.ok and len(ok.detections) == 1, ok.reason
    assert np.linalg.norm(ok.detections[0].T_base_object.position_m - np.array([0.5, 0, 0.03])) < 0.005
