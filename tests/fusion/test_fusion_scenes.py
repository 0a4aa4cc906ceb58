"""The whole fusion core on simulated scenes: order independence, two tracked sources, stale poses, 3-D."""

import logging
from collections import Counter

import numpy as np
import pytest

from benchmarks.pipeline_scene import Stamped, scene_messages
from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.messages import DoaFrame, SensorPose
from doanet.common.scene import load_scene
from doanet.services.fusion.core import Emission, Fusion, FusionSettings
from tests.paths import REPO_ROOT

TWO = REPO_ROOT / "deploy" / "scenes" / "two_sources.toml"
MS = 1_000_000


def _run(messages: list[Stamped], rng: np.random.Generator | None = None,
         **kw: object) -> tuple[list[Emission], Fusion]:
    fusion = Fusion(FusionSettings("lab", **kw), Counters(logging.getLogger("test")))  # type: ignore[arg-type]
    out = []
    for m in messages:
        if isinstance(m.message, DoaFrame):
            fusion.on_doa(m.message, m.arrival_ns)
        else:
            fusion.on_pose(m.message)
        if rng is None or rng.random() < 0.3:
            out += fusion.poll(None)
    return out + fusion.flush(), fusion


def _delayed(messages: list[Stamped], rng: np.random.Generator, max_delay_ms: float) -> list[Stamped]:
    """Every sensor's messages delayed by its own random amount (streams stay in order, interleave anyhow)."""
    lag = {m.message.sensor_id: rng.uniform(0, max_delay_ms * MS) for m in messages}
    jitter = rng.uniform(0, 20 * MS, len(messages))
    arrival = [m.arrival_ns + lag[m.message.sensor_id] + j for m, j in zip(messages, jitter, strict=True)]
    out, last = [], {}
    for i in np.argsort(arrival, kind="stable"):
        m = messages[int(i)]
        key = (m.message.sensor_id, type(m.message))
        assert last.get(key, -(10**18)) < m.message.t_ns  # per-stream order holds (jitter < period)
        last[key] = m.message.t_ns
        out.append(Stamped(int(arrival[i]), m.message))
    return out


@pytest.fixture(scope="module")
def two_sources() -> list[Stamped]:
    return scene_messages(load_scene(TWO), 0, 12.0, seed=11)


def test_shuffled_and_delayed_arrival_gives_the_same_estimates(two_sources: list[Stamped]) -> None:
    reference, _ = _run(two_sources)
    assert len(reference) > 100
    for seed in (1, 2):
        rng = np.random.default_rng(seed)
        shuffled, fusion = _run(_delayed(two_sources, rng, 80), rng)
        assert [encode(e.estimates) for e in shuffled] == [encode(e.estimates) for e in reference]
        assert fusion.counters.get("late") == 0


def test_two_sources_and_a_moving_robot_keep_two_stable_tracks(two_sources: list[Stamped]) -> None:
    scene = load_scene(TWO)
    emissions, fusion = _run(two_sources)
    ids: Counter[int] = Counter()
    errors = []
    for e in emissions:
        truths = [p[:2] for _, p in scene.active_sources(e.estimates.t_ns)]
        for src in e.estimates.sources:
            ids[src.track_id] += 1
            errors.append(min(np.linalg.norm(np.subtract(src.position_m[:2], t)) for t in truths))
            assert src.n_sensors >= 2 and np.isfinite(src.covariance_m2).all()
    assert sorted(ids) == [1, 2] and min(ids.values()) > 100  # 12 s at 10 Hz, both tracks all along
    assert np.mean(errors) < 0.2
    assert fusion.counters.get("closed_complete") > 0.95 * fusion.counters.get("groups")


def test_a_sensor_whose_poses_stop_is_stale_and_the_others_carry_on(two_sources: list[Stamped]) -> None:
    cut = 4_000 * MS
    messages = [m for m in two_sources if not (
        isinstance(m.message, SensorPose) and m.message.sensor_id == "rover-mic" and m.message.t_ns > cut)]
    emissions, fusion = _run(messages)
    assert fusion.counters.get("stale_pose") > 50
    late = [e for e in emissions if e.estimates.t_ns > cut + 500 * MS]
    assert late and all("rover-mic" not in s.sensor_ids for e in late for s in e.estimates.sources)
    assert {s.track_id for e in late for s in e.estimates.sources} == {1, 2}


def test_three_dimensional_fusion_with_elevations() -> None:
    scene = load_scene(TWO)
    messages = scene_messages(scene, 0, 4.0, seed=5, with_elevation=True)
    emissions, _ = _run(messages, dims=3)
    errors = []
    for e in emissions[-10:]:
        assert e.estimates.dims == 3
        truths = [p for _, p in scene.active_sources(e.estimates.t_ns)]
        errors += [min(np.linalg.norm(np.subtract(s.position_m, t)) for t in truths) for s in e.estimates.sources]
    assert errors and np.mean(errors) < 0.3
