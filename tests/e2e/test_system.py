"""The whole system as real processes: router, three robots' agents and the fusion."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode
from doanet.common.messages import SourceEstimates
from doanet.common.scene import load_scene
from doanet.services.sim.config import DEFAULT_SCENE
from doanet.services.sim.launcher import ProcessGroup, scene_graph
from tests.conftest import Collector, zenoh_config

pytestmark = pytest.mark.e2e


@pytest.fixture
def system(tmp_path: Path) -> Iterator[tuple[str, int, ProcessGroup]]:
    group = ProcessGroup(tmp_path / "logs")
    try:
        endpoint = group.start_router()
        epoch = time.time_ns()
        for spec in scene_graph(load_scene(DEFAULT_SCENE), str(DEFAULT_SCENE), "lab", endpoint, epoch,
                                doa_source="bearings"):
            group.start(spec)
        yield endpoint, epoch, group
    finally:
        group.stop()
        for log in sorted((tmp_path / "logs").glob("*.log")):
            print(f"--- {log.name}\n{log.read_text()[-2000:]}")


def test_three_robots_and_fusion_find_the_source(system: tuple[str, int, ProcessGroup]) -> None:
    endpoint, epoch, group = system
    scene = load_scene(DEFAULT_SCENE, epoch)
    assert len(scene.robots) == 3
    with zenoh.open(zenoh_config("client", connect=endpoint)) as session:
        collector = Collector(session, keys.sources("lab"), lambda b: decode(b, SourceEstimates))

        def close_to_truth(items: list[Any]) -> bool:
            for msg in items:
                truths = [p for _, p in scene.active_sources(msg.t_ns)]
                for src in msg.sources:
                    if any(np.linalg.norm(np.subtract(src.position_m[:2], t[:2])) < 0.5 for t in truths):
                        return True
            return False

        collector.wait_for(close_to_truth, timeout_s=60.0)
        collector.close()
    assert group.dead() == [], f"processes died: {group.dead()}"
    # A track seen in a scan claimed bearings of at least two sensors; a coasting one may have fewer.
    sources = [s for m in collector.items for s in m.sources]
    assert all(s.n_sensors == len(s.sensor_ids) for s in sources)
    assert all(s.coasting or len(s.sensor_ids) >= 2 for s in sources)


def test_ctrl_c_stops_every_process(system: tuple[str, int, ProcessGroup]) -> None:
    endpoint, _, group = system
    with zenoh.open(zenoh_config("client", connect=endpoint)) as session:
        Collector(session, keys.sources("lab"), lambda b: b).wait_for(lambda items: len(items) > 0, 60.0)
    for p in group.procs.values():
        p.send_signal(2)  # SIGINT, as Ctrl-C sends it
    deadline = time.monotonic() + 30.0  # generous: a busy 2-core machine stops seven processes slowly
    codes: dict[str, int | None] = {}
    for name, p in group.procs.items():
        try:
            codes[name] = p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            codes[name] = None  # still running
    assert set(codes.values()) == {0}, codes


def test_status_lists_every_service_with_counters(system: tuple[str, int, ProcessGroup]) -> None:
    endpoint, _, _ = system
    with zenoh.open(zenoh_config("client", connect=endpoint)) as session:
        Collector(session, keys.sources("lab"), lambda b: b).wait_for(lambda items: len(items) > 0, 60.0)
    out = subprocess.run([sys.executable, "-m", "doanet", "status", "--connect", endpoint],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    roles = sorted(s["role"] for s in report["status"])
    assert roles == ["doa-agent"] * 3 + ["fusion"] + ["pose-agent"] * 3 + ["router"]
    assert len(report["alive"]) == 8
    fusion = next(s for s in report["status"] if s["role"] == "fusion")
    assert fusion["estimates"] >= 1 and fusion["received"] > fusion["estimates"]
