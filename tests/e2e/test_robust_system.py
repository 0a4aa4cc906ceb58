"""Real processes: a killed fusion is restarted by the launcher and estimates resume; SIGTERM ends every
service quickly, also a fusion busy with a flood of input."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.messages import Detection, DoaFrame, SourceEstimates
from doanet.common.scene import load_scene
from doanet.services.sim.launcher import ProcessGroup, scene_graph
from tests.conftest import Collector, zenoh_config
from tests.paths import REPO_ROOT

pytestmark = pytest.mark.e2e
TWO = REPO_ROOT / "deploy" / "scenes" / "two_sources.toml"
STOP_BOUND_S = 2.0


def _flood(session: zenoh.Session, sensor_id: str, stop: threading.Event) -> None:
    """Long frames for a real sensor as fast as this thread can send them: the fusion is busy at SIGTERM."""
    frame = encode(DoaFrame(sensor_id, 1, time.time_ns(), tuple(Detection(0.1) for _ in range(64)), 0.1))
    while not stop.is_set():
        session.put(keys.doa("lab", sensor_id), frame)


def test_a_killed_fusion_comes_back_and_sigterm_ends_everything(tmp_path: Path) -> None:
    group = ProcessGroup(tmp_path / "logs")
    try:
        endpoint = group.start_router(timeout_s=90.0)
        epoch = time.time_ns()
        scene = load_scene(TWO, epoch)
        for spec in scene_graph(scene, str(TWO), "lab", endpoint, epoch, doa_source="bearings"):
            group.start(spec)
        with zenoh.open(zenoh_config("client", connect=endpoint)) as session:
            estimates = Collector(session, keys.sources("lab"), lambda b: decode(b, SourceEstimates))
            estimates.wait_for(lambda items: len(items) > 0, 90.0)
            group.procs["fusion"].send_signal(signal.SIGKILL)
            group.procs["fusion"].wait(10)
            assert group.restart_dead() == ["fusion"] and group.restarts["fusion"] == 1
            seen = len(estimates.items)
            estimates.wait_for(lambda items: len(items) > seen + 10, 90.0)
            stop = threading.Event()
            victim = sorted(s.sensor_id for r in scene.robots for s in r.sensors)[0]
            flood = threading.Thread(target=_flood, args=(session, victim, stop), daemon=True)
            flood.start()
            time.sleep(1.0)  # the flood is under way: the fusion's loop is busy when the signal comes
            start = time.monotonic()
            for p in group.procs.values():
                p.send_signal(signal.SIGTERM)
            exits = {}
            while len(exits) < len(group.procs) and time.monotonic() < start + 10:
                exits.update({n: time.monotonic() - start for n, p in group.procs.items()
                              if n not in exits and p.poll() is not None})
                time.sleep(0.01)
            stop.set()
            flood.join(10)
            estimates.close()
        assert {n: p.returncode for n, p in group.procs.items()} == dict.fromkeys(group.procs, 0)
        assert max(exits.values()) <= STOP_BOUND_S, exits
    finally:
        group.stop()
