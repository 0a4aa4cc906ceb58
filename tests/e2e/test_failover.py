"""Two fusion replicas on one site, real processes: kill -9 the active, the standby carries on.

The standby starts after the active has confirmed its track, so it can only publish the same id
because it adopted the active's (its own tracker numbers from 1 and its first estimate is later).
"""

from __future__ import annotations

import itertools
import json
import os
import queue
import signal
import time
from pathlib import Path
from typing import Any

import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode
from doanet.common.messages import SourceEstimates
from doanet.common.scene import load_scene
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec, scene_graph
from tests.conftest import zenoh_config

pytestmark = pytest.mark.e2e
SCENE = """
name = "still"
room_m = [6.0, 5.0, 3.0]
period_s = 600.0
[[sources]]
id = "speaker"
signal = "noise"
waypoints = [{ t_s = 0.0, position_m = [3.0, 2.5, 1.0] }]
active = [[0.0, 600.0]]
"""
ROBOTS = [("k1", 0.3, 0.3, 40.0), ("k2", 5.7, 0.3, 140.0), ("k3", 3.0, 4.7, -90.0)]


def _scene(tmp_path: Path) -> Path:
    text = SCENE + "".join(f'[[robots]]\nid = "{r}"\nposition_m = [{x}, {y}, 1.0]\nyaw_deg = {yaw}\n'
                           f'sensors = [{{ id = "{r}", array = "kinect", sigma_deg = 3.0 }}]\n'
                           for r, x, y, yaw in ROBOTS)
    path = tmp_path / "still.toml"
    path.write_text(text)
    return path


class Arrivals:
    """Estimates with their arrival times (monotonic s)."""

    def __init__(self, session: zenoh.Session, site: str) -> None:
        self.queue: queue.Queue[tuple[float, SourceEstimates]] = queue.Queue()
        self.items: list[tuple[float, SourceEstimates]] = []
        self._sub = session.declare_subscriber(
            keys.sources(site), lambda s: self.queue.put((time.monotonic(), decode(s.payload.to_bytes(),
                                                                                  SourceEstimates))))

    def until(self, t_end: float) -> None:
        while time.monotonic() < t_end:
            try:
                self.items.append(self.queue.get(timeout=0.05))
            except queue.Empty:
                pass

    def wait(self, predicate: Any, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"not met within {timeout_s} s; {len(self.items)} estimates")
            self.until(time.monotonic() + 0.1)

    def close(self) -> None:
        self._sub.undeclare()


def _status(session: zenoh.Session, service_id: str) -> dict[str, Any]:
    for reply in session.get(keys.status("lab", "fusion", service_id), timeout=3.0):
        if reply.ok is not None:
            return dict(json.loads(reply.ok.payload.to_bytes()))
    return {}


def _ids(items: list[tuple[float, SourceEstimates]]) -> set[int]:
    return {s.track_id for _, e in items for s in e.sources}


def test_standby_takes_over_within_2_s_with_the_same_track_ids(tmp_path: Path) -> None:
    scene = _scene(tmp_path)
    group = ProcessGroup(tmp_path / "logs")
    try:
        endpoint = group.start_router()
        specs = scene_graph(load_scene(scene), str(scene), "lab", endpoint, time.time_ns(), doa_source="bearings")
        for spec in specs[:-1]:
            group.start(spec)
        fusion = {**specs[-1].env, "DOANET_REPLICA": "true"}
        active = group.start(ProcessSpec("fusion-a", ("fusion",), {**fusion, "DOANET_SERVICE_ID": "fusion-a"}))
        with zenoh.open(zenoh_config("client", connect=endpoint)) as session:
            seen = Arrivals(session, "lab")
            seen.wait(lambda: len(seen.items) >= 10, 40.0)
            group.start(ProcessSpec("fusion-b", ("fusion",), {**fusion, "DOANET_SERVICE_ID": "fusion-b"}))
            deadline = time.monotonic() + 30.0
            while _status(session, "fusion-b").get("replica", {}).get("ids_adopted", 0) < 1:
                assert time.monotonic() < deadline, "the standby never adopted the active's track id"
                seen.until(time.monotonic() + 0.2)
            assert _status(session, "fusion-b")["replica"]["active"] is False
            seen.until(time.monotonic() + 1.0)
            before = _ids(seen.items[-10:])
            assert len(before) == 1, f"one still source, one track: {before}"
            os.killpg(active.pid, signal.SIGKILL)
            killed = time.monotonic()
            active.wait()
            seen.until(killed + 5.0)
            after = [(t, e) for t, e in seen.items if t > killed + 0.05]
            assert after, "no estimate after the active replica died"
            assert after[0][0] - killed < 2.0, f"first estimate {after[0][0] - killed:.2f} s after the kill"
            gaps = [b[0] - a[0] for a, b in itertools.pairwise(after)]
            assert max(gaps, default=0.0) < 1.0 and after[-1][0] > killed + 4.0
            assert _ids(after) == before
            status = _status(session, "fusion-b")["replica"]
            assert status["active"] is True and status["takeovers"] == 1
            print(f"takeover: first estimate {after[0][0] - killed:.3f} s after kill -9; ids {sorted(before)}")
            seen.close()
        assert group.dead() == ["fusion-a"]
    finally:
        group.stop()
        for log in sorted((tmp_path / "logs").glob("*.log")):
            print(f"--- {log.name}\n{log.read_text()[-1200:]}")
