"""Record a live fusion run on real zenoh, replay it into a fresh fusion: the estimates are the same."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from benchmarks.pipeline_scene import scene_messages
from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.config import load_config
from doanet.common.messages import DoaFrame, SourceEstimates
from doanet.common.scene import load_scene
from doanet.services.clients import record, replay
from doanet.services.fusion import service as fusion_service
from tests.conftest import Collector, zenoh_config
from tests.paths import REPO_ROOT
from tests.services.test_fusion_zenoh import _wait_alive

TWO = REPO_ROOT / "deploy" / "scenes" / "two_sources.toml"
# What a replay cannot reproduce is kept out of the way: a group closed by the idle wall-clock timeout (the
# fusion thread starved on a busy machine) and a clock offset measured from arrival times beyond the deadband
# (one sensor's frames queued for a whole epoch) depend on when messages arrive, not on what they say.
WALL_CLOCK_FREE = {"DOANET_TIMEOUT_S": "2", "DOANET_CLOCK_DEADBAND_S": "0.4"}
QUIET_S = 3.5  # longer than the idle timeout, so the last group's estimate is in


@pytest.fixture
def start(router_endpoint: str) -> Iterator[Callable[[Callable[..., object], object], threading.Event]]:
    """Run ``target(session, cfg, stop)`` in a thread with its own session; everything stops at the end."""
    running: list[tuple[threading.Thread, threading.Event, zenoh.Session]] = []

    def _start(target: Callable[..., object], cfg: object) -> threading.Event:
        session = zenoh.open(zenoh_config("client", connect=router_endpoint))
        stop = threading.Event()
        thread = threading.Thread(target=target, args=(session, cfg, stop), daemon=True)
        thread.start()
        running.append((thread, stop, session))
        return stop

    yield _start
    for thread, stop, session in running:
        stop.set()
        thread.join(10)
        session.close()


def _settled(collector: Collector, quiet_s: float = 1.5, timeout_s: float = 30.0) -> list[SourceEstimates]:
    """Everything the collector gets until nothing new has come for ``quiet_s``."""
    deadline = time.monotonic() + timeout_s
    count, since = -1, time.monotonic()
    while time.monotonic() < deadline:
        try:
            collector.wait_for(lambda items, seen=count: len(items) > seen, 0.2)
        except AssertionError:
            pass
        if len(collector.items) != count:
            count, since = len(collector.items), time.monotonic()
        elif time.monotonic() - since > quiet_s:
            return list(collector.items)
    raise AssertionError(f"estimates still coming after {timeout_s} s")


def _content(items: list[SourceEstimates]) -> list[tuple[object, ...]]:
    return [(e.seq, e.t_ns, e.dims, e.algorithm, e.sources) for e in items]


def test_replay_into_a_fresh_fusion_gives_the_live_estimates(
        router_endpoint: str, client: zenoh.Session, tmp_path: Path,
        start: Callable[[Callable[..., object], object], threading.Event]) -> None:
    env = {"DOANET_CONNECT": router_endpoint, **WALL_CLOCK_FREE}
    start(fusion_service.run, load_config(fusion_service.FusionConfig, env={**env, "DOANET_SERVICE_ID": "live"}))
    file = tmp_path / "live.mcap"
    stop_recording = start(record.run, load_config(record.RecordConfig, env={**env, "DOANET_FILE": str(file)}))
    _wait_alive(client, "fusion")
    _wait_alive(client, "record")
    live = Collector(client, keys.sources("lab"), lambda b: decode(b, SourceEstimates))
    messages = scene_messages(load_scene(TWO), time.time_ns(), 4.0, seed=2)
    publishers: dict[str, zenoh.Publisher] = {}
    for m in messages:  # at the recorded pace, as robots would publish
        kind = "doa" if isinstance(m.message, DoaFrame) else "pose"
        key = (keys.doa if kind == "doa" else keys.pose)("lab", m.message.sensor_id)
        if key not in publishers:
            publishers[key] = client.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        time.sleep(max(0.0, (m.arrival_ns - time.time_ns()) / 1e9))
        publishers[key].put(encode(m.message))
    live_items = _settled(live, QUIET_S)
    stop_recording.set()
    assert len(live_items) > 25 and len({s.track_id for e in live_items for s in e.sources}) >= 2
    assert [decode(s.payload, SourceEstimates) for s in _recorded_sources(file)] == live_items

    start(fusion_service.run, load_config(fusion_service.FusionConfig, env={
        **env, "DOANET_SITE": "again", "DOANET_SERVICE_ID": "fresh"}))
    _wait_alive(client, "fusion")
    fresh = Collector(client, keys.sources("again"), lambda b: decode(b, SourceEstimates))
    replayed = replay.run(client, load_config(replay.ReplayConfig, env={
        **env, "DOANET_SITE": "again", "DOANET_FILE": str(file), "DOANET_SPEED": "4", "DOANET_WAIT_S": "0.3"}),
        threading.Event())
    assert replayed == len(messages)
    again = _settled(fresh, QUIET_S)
    for i, (a, b) in enumerate(zip(_content(again), _content(live_items), strict=False)):
        assert a == b, f"estimate {i} of {len(live_items)} differs:\nreplay {a}\nlive   {b}"
    assert len(again) == len(live_items)


def _recorded_sources(file: Path) -> list[replay.Recorded]:
    _wait_for_file_closed(file)
    return list(replay.read(file, ("sources",)))


def _wait_for_file_closed(file: Path, timeout_s: float = 10.0) -> None:
    """The recorder writes the MCAP footer when it stops; wait until the file ends with the magic bytes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if file.exists() and file.read_bytes()[-8:] == b"\x89MCAP0\r\n":
            return
        time.sleep(0.05)
    raise AssertionError(f"{file} was not finished within {timeout_s} s")
