"""Grouping by message time: complete, watermark and idle-timeout closing; late, duplicate, gone sensors."""

import numpy as np
import pytest

from doanet.common.messages import DoaFrame
from doanet.services.fusion.grouping import Grouper, window_for_site

MS = 1_000_000


def _f(sensor: str, t_ms: float) -> DoaFrame:
    return DoaFrame(sensor, int(t_ms), int(t_ms * MS), (), 0.1)


def _shape(groups: list) -> list[list[tuple[str, int]]]:
    return [[(f.sensor_id, f.t_ns // MS) for f in g.frames] for g in groups]


def _warm(g: Grouper, sensors: str) -> None:
    """Every sensor sends frames at 0..400 ms, past the start-up ``latency``; then everything has closed."""
    for t in range(0, 500, 100):
        for s in sensors:
            g.add(_f(s, t))
    assert [grp.closed_by for grp in g.pop_ready()][-1] == "complete" and len(g) == 0


def test_window_allows_for_sound_travel() -> None:
    assert window_for_site(10.0, 0.0) == pytest.approx(0.02915, abs=1e-4)


def test_a_group_closes_as_soon_as_every_live_sensor_is_in() -> None:
    g = Grouper(60 * MS, 150 * MS)
    _warm(g, "abc")
    g.add(_f("a", 1100))
    g.add(_f("b", 1120))
    assert g.pop_ready() == []  # c still to come
    g.add(_f("c", 1110))
    [group] = g.pop_ready()
    assert _shape([group]) == [[("a", 1100), ("b", 1120), ("c", 1110)]] and group.closed_by == "complete"


def test_one_frame_per_sensor_per_window_and_the_rest_in_later_groups() -> None:
    g = Grouper(50 * MS, 0)
    for sensor, t in [("a", 0), ("b", 30), ("a", 40), ("c", 120), ("b", 130)]:
        g.add(_f(sensor, t))
    assert _shape(g.flush()) == [[("a", 0), ("b", 30)], [("a", 40)], [("b", 130), ("c", 120)]]


def test_a_lagging_sensor_holds_nobody_up_and_its_frame_is_late() -> None:
    g = Grouper(60 * MS, 150 * MS)
    _warm(g, "abc")
    for t in (1100, 1200):
        g.add(_f("a", t))
        g.add(_f("b", t))
    assert g.pop_ready() == []
    g.add(_f("a", 1310))  # the newest time is now 150 ms past the first group's end
    [group] = g.pop_ready()
    assert group.closed_by == "watermark" and _shape([group]) == [[("a", 1100), ("b", 1100)]]
    assert g.add(_f("c", 1100)) == "late"


def test_a_sensor_whose_token_vanished_is_not_waited_for() -> None:
    g = Grouper(60 * MS, 150 * MS)
    _warm(g, "abc")
    g.add(_f("a", 1100))
    g.add(_f("b", 1100))
    assert g.pop_ready() == []
    g.sensor_gone("c")
    assert [grp.closed_by for grp in g.pop_ready()] == ["complete"]
    assert g.live_sensors() == ["a", "b"]
    g.add(_f("c", 1200))  # back: waited for again
    assert "c" in g.live_sensors()


def test_a_silent_sensor_stops_being_waited_for_after_its_timeout() -> None:
    g = Grouper(60 * MS, 150 * MS, sensor_timeout_ns=500 * MS)
    _warm(g, "abc")
    for t in range(500, 1500, 100):
        g.add(_f("a", t))
        g.add(_f("b", t))
    closed = g.pop_ready()
    assert "c" not in g.live_sensors()
    assert [grp.closed_by for grp in closed][-1] == "complete"  # the latest groups no longer wait for c


def test_the_idle_timeout_needs_an_idle_caller_and_enough_wall_time() -> None:
    g = Grouper(60 * MS, 150 * MS, timeout_ns=300 * MS)
    _warm(g, "abc")
    g.add(_f("a", 1100), arrival_ns=1000 * MS)
    assert g.pop_ready(None) == []
    assert g.pop_ready(1000 * MS + 509 * MS) == []
    [group] = g.pop_ready(1000 * MS + 510 * MS)
    assert group.closed_by == "timeout"


def test_unsettled_poses_hold_a_complete_group_until_they_settle() -> None:
    settled = {"a": True}
    g = Grouper(60 * MS, 150 * MS, settled=lambda s, t: settled.get(s, True))
    _warm(g, "ab")
    settled["a"] = False
    g.add(_f("a", 1000))
    g.add(_f("b", 1000))
    assert g.pop_ready() == []
    settled["a"] = True
    assert [grp.closed_by for grp in g.pop_ready()] == ["complete"]


def test_the_watermark_waits_for_a_pose_behind_the_doas_up_to_pose_wait() -> None:
    """A replay (or a second publisher) may deliver a DOA ahead of the pose sent before it: the group waits."""
    settled = {"a": True}
    g = Grouper(60 * MS, 150 * MS, settled=lambda s, t: settled.get(s, True), pose_wait_ns=200 * MS)
    _warm(g, "ab")
    settled["a"] = False
    g.add(_f("a", 1000))
    g.add(_f("b", 1000))
    g.add(_f("b", 1220))  # the watermark passes the first group's end + latency
    assert g.pop_ready() == []
    settled["a"] = True
    assert [grp.closed_by for grp in g.pop_ready()] == ["watermark"]
    settled["a"] = False  # a robot whose poses stopped: its groups close pose_wait later, not never
    g.add(_f("a", 1500))
    g.add(_f("b", 1720))
    assert _shape(g.pop_ready()) == [[("b", 1220)]]  # b's own group before; a's waits
    g.add(_f("b", 1920))
    assert _shape(g.pop_ready()) == [[("a", 1500)]]


def test_duplicates_are_refused_and_each_frame_is_used_once() -> None:
    g = Grouper(60 * MS, 150 * MS)
    _warm(g, "ab")
    assert g.add(_f("a", 1000)) == "ok"
    assert g.add(_f("a", 1000)) == "duplicate"
    g.add(_f("b", 1000))
    [group] = g.pop_ready()
    assert len(group.frames) == 2 and len(g) == 0
    assert g.add(_f("a", 1000)) == "late"


def _stream(rng: np.random.Generator, sensors: str, n: int) -> list[DoaFrame]:
    """10 Hz frames of every sensor with +-8 ms capture jitter, in time order."""
    frames = [_f(s, k * 100 + rng.uniform(-8, 8)) for k in range(1, n + 1) for s in sensors]
    return sorted(frames, key=lambda f: f.t_ns)


def _arrivals(rng: np.random.Generator, frames: list[DoaFrame], max_delay_ms: float) -> list[DoaFrame]:
    """Each frame delayed by up to ``max_delay_ms`` (less than a period, so one sensor's frames stay in order)."""
    delays = rng.uniform(0, max_delay_ms, len(frames))
    return [frames[i] for i in np.argsort([f.t_ns / MS + d for f, d in zip(frames, delays, strict=True)])]


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_shuffled_and_delayed_arrival_gives_the_same_groups(seed: int) -> None:
    rng = np.random.default_rng(seed)
    frames = _stream(rng, "abcd", 30)
    reference = Grouper(60 * MS, 150 * MS)
    for f in frames:
        reference.add(f)
    expected = _shape(reference.pop_ready() + reference.flush())
    g = Grouper(60 * MS, 150 * MS)
    got = []
    for f in _arrivals(rng, frames, 90):
        assert g.add(f) == "ok", f"{f.sensor_id} {f.t_ns / MS:.1f} ms late"
        if rng.random() < 0.5:  # polled at arbitrary moments, as a busy or idle loop would
            got += g.pop_ready()
    assert _shape(got + g.flush()) == expected
    assert all(len(grp) == 4 for grp in expected[1:])  # every group but the start-up one has every sensor
