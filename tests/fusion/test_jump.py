"""A speaker who went quiet and spoke again at the next spot: the old track is ended, not dragged there.

Issue 11's 3-D demo under load (``benchmarks/demo_audio --scene three_d --dims 3 --drop 0.3``, seed 3): the
track coasted 1.4 s at the old spot, then took two sensors' bearings of the new spot and a third sensor's
stray (mirror) bearing near its prediction; the update from the old spot put it where neither spot is, out
of the room, and it ran on from there for 2 s.
"""

from __future__ import annotations

import math

import numpy as np

from doanet.services.fusion.observations import Bearings, Observation
from doanet.services.fusion.tracking import Track, Tracker, TrackerSettings

OLD = np.array([2.0, 2.6])
NEW = np.array([4.2, 3.2])
SENSORS = [np.array([0.3, 0.3, 1.0]), np.array([5.7, 0.3, 1.0]), np.array([3.0, 4.7, 1.0])]
SIGMA = math.radians(4.0)
T_NS = 10**12


def _bearings(targets: list[np.ndarray]) -> Bearings:
    """One noise-free bearing per sensor, sensor k's pointing at ``targets[k]``."""
    obs = tuple(Observation(f"s{k}", T_NS, s, SIGMA, 0.0) for k, s in enumerate(SENSORS))
    az = [math.atan2(t[1] - s[1], t[0] - s[0]) for s, t in zip(SENSORS, targets, strict=True)]
    return Bearings(obs, np.arange(3), np.zeros(3, dtype=np.intp), np.array(az), None)


def _after_the_pause(settings: TrackerSettings, unseen_s: float) -> Tracker:
    """A confirmed track at the old spot, unseen for ``unseen_s`` (grown to 0.75 m), then one scan: two
    sensors hear the new spot, the third a stray bearing through the old one."""
    tracker = Tracker(settings)
    p = np.diag([0.75**2, 0.75**2, 0.3, 0.3])
    tracker.tracks.append(Track(np.r_[OLD, 0.0, 0.0], p, T_NS, T_NS - int(unseen_s * 1e9), track_id=1,
                                seen=[False] * 4))
    tracker.step(T_NS + 100_000_000, _bearings([NEW, NEW, OLD]))
    return tracker


def test_a_track_back_from_a_pause_on_bearings_that_fit_no_one_place_is_ended() -> None:
    assert _after_the_pause(TrackerSettings(), 1.3).tracks == []
    # without the rule the track is updated to a place 1.6 m from the new spot and 0.9 m from the old one
    dragged = _after_the_pause(TrackerSettings(jump_sigmas=0.0), 1.3).tracks
    assert len(dragged) == 1 and not dragged[0].coasting
    assert np.linalg.norm(dragged[0].position_m - NEW) > 1.0 and np.linalg.norm(dragged[0].position_m - OLD) > 0.5


def test_a_track_unseen_for_a_moment_that_takes_a_stray_bearing_is_kept() -> None:
    assert [tr.track_id for tr in _after_the_pause(TrackerSettings(), 0.5).tracks] == [1]


def test_a_track_long_unseen_is_held_while_the_sensors_hear_something_else_and_published_through_silence() -> None:
    far_away = np.array([5.5, 4.5])  # a new source whose bearings fit no track: nothing for the old one
    for settings, held in ((TrackerSettings(), True), (TrackerSettings(hold_unseen_ns=0), False)):
        tracker = Tracker(settings)
        tracker.tracks.append(Track(np.r_[OLD, 0.0, 0.0], np.diag([0.2, 0.2, 0.3, 0.3]), T_NS,
                                    T_NS - 1_100_000_000, track_id=1, seen=[False] * 4))
        silence = Bearings(_bearings([OLD] * 3).observations, np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp),
                           np.zeros(0), None)
        (tr,) = tracker.step(T_NS + 100_000_000, silence)
        assert tr.coasting and not tr.held, "through silence a coasting track is still published"
        (tr,) = tracker.step(T_NS + 200_000_000, _bearings([far_away] * 3))
        assert tr.coasting and tr.held is held
