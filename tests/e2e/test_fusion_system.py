"""Real processes: router, four robots' agents (one robot moving), fusion; two sources tracked with stable ids."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode
from doanet.common.messages import SourceEstimates
from doanet.common.scene import Scene, load_scene
from doanet.services.sim.launcher import ProcessGroup, scene_graph
from tests.conftest import Collector, zenoh_config
from tests.paths import REPO_ROOT

pytestmark = pytest.mark.e2e
TWO = REPO_ROOT / "deploy" / "scenes" / "two_sources.toml"


def _truth_index(scene_truths: list[np.ndarray], position_m: tuple[float, float, float]) -> tuple[int, float]:
    errors = [float(np.linalg.norm(np.subtract(position_m[:2], t[:2]))) for t in scene_truths]
    return int(np.argmin(errors)), min(errors)


def _estimates(tmp_path: Path, scene_file: Path, wait: Callable[[Collector, Scene], int],
               extra: dict[str, dict[str, str]] | None = None) -> tuple[Scene, list[SourceEstimates]]:
    """A scene's graph as real processes (bearings): the estimates from the index ``wait`` returns on."""
    group = ProcessGroup(tmp_path / "logs")
    try:
        endpoint = group.start_router()
        epoch = time.time_ns()
        scene = load_scene(scene_file, epoch)
        for spec in scene_graph(scene, str(scene_file), "lab", endpoint, epoch, extra, doa_source="bearings"):
            group.start(spec)
        with zenoh.open(zenoh_config("client", connect=endpoint)) as session:
            collector = Collector(session, keys.sources("lab"), lambda b: decode(b, SourceEstimates))
            start = wait(collector, scene)
            collector.close()
        assert group.dead() == [], f"processes died: {group.dead()}"
    finally:
        group.stop()
        for log in sorted((tmp_path / "logs").glob("*.log")):
            print(f"--- {log.name}\n{log.read_text()[-1500:]}")
    return scene, collector.items[start:]


def test_two_sources_and_a_moving_robot_are_tracked_with_stable_ids(tmp_path: Path) -> None:
    def two_then_4_s_more(collector: Collector, _: Scene) -> int:
        collector.wait_for(lambda items: any(len(m.sources) == 2 for m in items), timeout_s=90.0)
        start = len(collector.items)
        collector.wait_for(lambda items: len(items) >= start + 40, timeout_s=60.0)  # ~4 s more
        return start

    scene, estimates = _estimates(tmp_path, TWO, two_then_4_s_more)
    assert len(scene.robots) == 4 and len(scene.sources) == 2
    source_of_track: dict[int, set[int]] = {}
    errors, rover_used = [], 0
    for msg in estimates:
        truths = [p for _, p in scene.active_sources(msg.t_ns)]
        for src in msg.sources:
            index, error = _truth_index(truths, src.position_m)
            source_of_track.setdefault(src.track_id, set()).add(index)
            errors.append(error)
            rover_used += "rover-mic" in src.sensor_ids
    assert len(source_of_track) == 2, f"tracks {source_of_track}: two sources, two ids for the whole run"
    assert all(len(s) == 1 for s in source_of_track.values()) and set().union(*source_of_track.values()) == {0, 1}
    assert np.median(errors) < 0.3 and rover_used > 0.8 * len(errors)


def test_three_robots_with_3d_sensors_localize_in_3d_as_real_processes(tmp_path: Path) -> None:
    three_d = REPO_ROOT / "deploy" / "scenes" / "three_d.toml"  # composite 3-D sensors: azimuth and elevation
    extra = {"doa-agent": {"DOANET_ELEVATION": "1"}, "fusion": {"DOANET_DIMS": "3"}}

    def forty(collector: Collector, scene: Scene) -> int:
        # Estimated sources while the speaker talks: its tracks coast through the silences between spots
        # (a busy machine starts the services late, and the first 40 estimates then span a silence).
        def talking(items: list[SourceEstimates]) -> int:
            return sum(len(m.sources) for m in items if scene.active_sources(m.t_ns))
        collector.wait_for(lambda items: talking(items) >= 40, timeout_s=90.0)
        return 0

    scene, estimates = _estimates(tmp_path, three_d, forty, extra)
    errors = [np.subtract(src.position_m, p) for msg in estimates for src in msg.sources
              for _, p in scene.active_sources(msg.t_ns)[:1]]
    assert len(errors) >= 40
    assert np.median(np.linalg.norm(errors, axis=1)) < 0.5  # 3-D distance: the height is estimated too
    assert np.median(np.abs(np.asarray(errors)[:, 2])) < 0.3
