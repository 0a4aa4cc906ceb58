"""The doa-agent answers status queries also while its source waits (a lost device), and stops promptly."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from doanet.common import keys
from doanet.common.config import load_config
from doanet.common.messages import Detection
from doanet.services.doa_agent import service
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.sim.config import DEFAULT_SCENE
from tests.conftest import zenoh_config


def test_status_is_answered_while_the_source_waits(router_endpoint: str, monkeypatch: pytest.MonkeyPatch) -> None:
    def waiting_source(cfg: DoaAgentConfig, stop: threading.Event,
                       counters: object) -> Iterator[tuple[int, tuple[Detection, ...]]]:
        yield time.time_ns(), (Detection(0.3),)
        stop.wait()  # the device is gone: nothing more until the agent stops

    monkeypatch.setattr(service, "detections", waiting_source)
    cfg = load_config(DoaAgentConfig, env={"DOANET_SCENE": str(DEFAULT_SCENE), "DOANET_SENSOR_ID": "kinect-sw",
                                           "DOANET_CONNECT": router_endpoint, "DOANET_SITE": "lab"})
    stop = threading.Event()
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as agent_session, \
            zenoh.open(zenoh_config("client", connect=router_endpoint)) as client:
        agent = threading.Thread(target=service.run, args=(agent_session, cfg, stop))
        agent.start()
        try:
            replies: list[dict[str, object]] = []
            deadline = time.monotonic() + 10.0
            while not any(r.get("frames") == 1 for r in replies) and time.monotonic() < deadline:
                time.sleep(0.2)
                replies = [json.loads(r.ok.payload.to_bytes()) for r in client.get(keys.status("lab", "**"),
                                                                                  timeout=2.0) if r.ok]
            assert any(r.get("frames") == 1 for r in replies), replies
        finally:
            stop.set()
            agent.join(timeout=10.0)
        assert not agent.is_alive()
