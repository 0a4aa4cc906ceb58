"""The fusion service on a real zenoh router: messages in, estimates and status out."""

import json
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.config import load_config
from doanet.common.messages import SourceEstimates
from doanet.services.fusion import service as fusion_service
from tests.conftest import Collector, zenoh_config
from tests.services.test_fusion_core import SENSORS, SOURCE, _doa, _pose


@pytest.fixture
def running_fusion(router_endpoint: str) -> Iterator[None]:
    cfg = load_config(fusion_service.FusionConfig, env={"DOANET_CONNECT": router_endpoint,
                                                        "DOANET_SERVICE_ID": "f1", "DOANET_LATENCY_S": "0.05"})
    stop = threading.Event()
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        thread = threading.Thread(target=fusion_service.run, args=(session, cfg, stop), daemon=True)
        thread.start()
        yield
        stop.set()
        thread.join(5)
        assert not thread.is_alive()


def _wait_alive(client: zenoh.Session, role: str, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in client.liveliness().get(keys.alive("lab", role, "**"), timeout=1.0)):
            return
        time.sleep(0.05)
    raise AssertionError(f"no {role} liveliness token within {timeout_s} s")


def test_estimates_and_status_over_zenoh(running_fusion: None, client: zenoh.Session,
                                         collect: Callable[[str, Callable[[bytes], Any]], Collector]) -> None:
    _wait_alive(client, "fusion")
    estimates = collect(keys.sources("lab"), lambda b: decode(b, SourceEstimates))
    client.put(keys.doa("lab", "a"), b"not msgpack at all")
    deadline = time.monotonic() + 10
    while not estimates.items and time.monotonic() < deadline:
        t = time.time_ns()
        for s in SENSORS:
            client.put(keys.pose("lab", s), encode(_pose(s, t)))
            client.put(keys.doa("lab", s), encode(_doa(s, t)))
        try:
            estimates.wait_for(lambda items: len(items) > 0, 0.3)
        except AssertionError:
            pass
    [first, *_] = estimates.items
    assert np.allclose(first.sources[0].position_m[:2], SOURCE[:2], atol=1e-3)
    replies = [json.loads(r.ok.payload.to_bytes()) for r in client.get(keys.status("lab", "fusion", "f1"),
                                                                       timeout=5.0) if r.ok is not None]
    assert replies and replies[0]["role"] == "fusion"
    assert replies[0]["rejected"]["bad_msgpack"] == 1
    assert replies[0]["estimates"] >= 1
    assert replies[0]["gc"]["frozen_objects"] > 10_000  # modules and start-up state are out of full collections


def _status(client: zenoh.Session) -> dict[str, Any]:
    replies = [json.loads(r.ok.payload.to_bytes()) for r in client.get(keys.status("lab", "fusion", "f1"),
                                                                       timeout=5.0) if r.ok is not None]
    assert replies
    reply: dict[str, Any] = replies[0]
    return reply


def test_a_sensor_whose_liveliness_token_vanishes_drops_out(running_fusion: None, client: zenoh.Session) -> None:
    _wait_alive(client, "fusion")
    token = client.liveliness().declare_token(keys.alive("lab", "doa-agent", "c"))
    time.sleep(0.2)  # the token must be seen alive before its end can be
    token.undeclare()
    deadline = time.monotonic() + 10
    while _status(client).get("sensors_gone", 0) < 1:
        assert time.monotonic() < deadline, "the fusion never noticed the token vanish"
        time.sleep(0.1)
    status = _status(client)
    assert {"p50", "p90", "p99", "max"} <= set(status["latency_ms"]) and status["live_sensors"] == 0
