"""Sensor after sensor: a sensor's bearings are weighed against the track the sensors before it sharpened.

Weighed against the wide predicted track alone, a bearing of another source (or clutter) a few degrees from
the track's own takes half the probability and pulls the update towards it; once the other sensors have
placed the track, the same two bearings are told apart (issue 11: close tracks pulled together).
"""

import math

import numpy as np

from doanet.services.fusion.observations import Bearings, Observation
from doanet.services.fusion.tracking import Track, Tracker, TrackerSettings

TRUTH = np.array([5.0, 5.0])
# s0-s2 place the source; s3 hears it (90 deg) and, 10 deg off, something else
SENSORS = np.array([[0.0, 5.0, 1.0], [0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [5.0, 0.0, 1.0]])


def _bearings() -> Bearings:
    obs = tuple(Observation(f"s{i}", 0, s, math.radians(3.0), 0.0) for i, s in enumerate(SENSORS))
    az = [math.atan2(TRUTH[1] - s[1], TRUTH[0] - s[0]) for s in SENSORS]
    return Bearings(obs, np.array([0, 1, 2, 3, 3]), np.array([0, 0, 0, 0, 1]),
                    np.array([*az, az[3] + math.radians(10.0)]), None)


def _error_after_one_scan(sequential_max_sensors: int, mixture_covariance: bool = False) -> float:
    tracker = Tracker(TrackerSettings(sequential_max_sensors=sequential_max_sensors,
                                      mixture_covariance=mixture_covariance))
    # a confirmed track on the source, its position known to 1 m (it has coasted a while), and another one
    # far off (a lone track is updated jointly: nobody contests its bearings)
    tracker.tracks = [Track(np.array([*TRUTH, 0.0, 0.0]), np.diag([1.0, 1.0, 0.1, 0.1]), 0, 0, track_id=1,
                            seen=[True] * 4),
                      Track(np.array([15.0, 12.0, 0.0, 0.0]), np.diag([0.1, 0.1, 0.1, 0.1]), 0, 0, track_id=2,
                            seen=[True] * 4)]
    track = tracker.step(100_000_000, _bearings())[0]
    assert track.track_id == 1
    return float(np.linalg.norm(track.position_m - TRUTH))


def test_a_bearing_near_the_tracks_own_is_told_apart_once_the_other_sensors_placed_it() -> None:
    joint, sequential = _error_after_one_scan(0), _error_after_one_scan(16)
    assert sequential < 0.07, "the 10 degree neighbour hardly moves the sharpened track"
    assert joint > 2 * sequential, "weighed against the wide prediction it pulls the track off (the old way)"


def test_with_the_mixture_covariance_the_sensors_before_still_tell_the_neighbour_apart() -> None:
    # The default keeps each sensor's doubt in the covariance, so the track is a little less sharp when s3's
    # two bearings are weighed (measured: 0.072 m off against 0.053 m with the combined covariance).
    joint, sequential = _error_after_one_scan(0), _error_after_one_scan(16, mixture_covariance=True)
    assert sequential < 0.09
    assert joint > 1.5 * sequential
