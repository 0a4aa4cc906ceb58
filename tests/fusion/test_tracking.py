"""Constant-velocity Kalman tracking: filtering, birth, confirmation, deletion and stable ids."""

import numpy as np

from doanet.services.fusion.tracking import Measurement, Tracker, TrackerSettings

MS = 1_000_000


def _m(x: float, y: float, sd: float = 0.1, n_sensors: int = 3) -> Measurement:
    return Measurement(np.array([x, y]), sd**2 * np.eye(2), n_sensors)


def test_filtered_track_beats_raw_measurements_and_learns_the_velocity() -> None:
    rng = np.random.default_rng(0)
    tracker = Tracker(TrackerSettings(measurement_floor_m=0.0))
    raw, filtered = [], []
    for k in range(100):
        t = k * 100 * MS
        truth = np.array([1.0 + 0.5 * k * 0.1, 2.0])  # 0.5 m/s along x
        meas = _m(*(truth + rng.normal(0, 0.2, 2)), sd=0.2)
        out = tracker.step(t, [meas])
        if k >= 20 and out:
            [(_, track)] = out
            raw.append(np.linalg.norm(meas.position_m - truth))
            filtered.append(np.linalg.norm(track.position_m - truth))
    assert len(filtered) == 80
    assert np.mean(filtered) < 0.6 * np.mean(raw)
    [track] = tracker.tracks
    assert abs(track.x[2] - 0.5) < 0.15 and abs(track.x[3]) < 0.15
    assert np.all(np.linalg.eigvalsh(track.covariance_m2) < 0.2**2)


def test_birth_confirmation_and_ids_in_confirmation_order() -> None:
    tracker = Tracker(TrackerSettings(confirm_hits=3))
    assert tracker.step(0, [_m(0, 0)]) == []
    assert tracker.step(100 * MS, [_m(0, 0), _m(5, 5)]) == []
    [(m, first)] = tracker.step(200 * MS, [_m(5, 5), _m(0, 0)])
    assert m == 1 and first.track_id == 1  # the source seen since t=0 is confirmed first
    out = tracker.step(300 * MS, [_m(5, 5), _m(0, 0)])
    assert [(i, tr.track_id) for i, tr in out] == [(1, 1), (0, 2)]


def test_deletion_after_silence_and_a_new_id_for_what_comes_back() -> None:
    tracker = Tracker(TrackerSettings(confirm_hits=2, delete_after_ns=500 * MS))
    tracker.step(0, [_m(1, 1)])
    [(_, track)] = tracker.step(100 * MS, [_m(1, 1)])
    assert track.track_id == 1
    assert tracker.step(500 * MS, []) == [] and len(tracker.tracks) == 1  # coasting, not yet deleted
    tracker.step(700 * MS, [])
    assert tracker.tracks == [] and tracker.deleted == 1
    tracker.step(800 * MS, [_m(1, 1)])
    [(_, again)] = tracker.step(900 * MS, [_m(1, 1)])
    assert again.track_id == 2


def test_a_one_off_false_estimate_never_gets_an_id() -> None:
    tracker = Tracker(TrackerSettings(confirm_hits=3, tentative_timeout_ns=300 * MS))
    tracker.step(0, [_m(1, 1), _m(9, -4)])
    for k in range(1, 6):
        tracker.step(k * 100 * MS, [_m(1, 1)])
    assert sorted(tr.track_id for tr in tracker.tracks) == [1] and tracker.confirmed == 1


def test_a_measurement_outside_the_gate_starts_its_own_track() -> None:
    tracker = Tracker(TrackerSettings(confirm_hits=1))
    [(_, a)] = tracker.step(0, [_m(0, 0)])
    out = tracker.step(100 * MS, [_m(3, 0)])  # 3 m in 0.1 s: not the same source
    assert [tr.track_id for _, tr in out] == [2] and a.track_id == 1
    assert len(tracker.predicted(200 * MS)) == 2


def test_two_sensor_estimates_update_tracks_but_never_start_one() -> None:
    tracker = Tracker(TrackerSettings(confirm_hits=2, birth_min_sensors=3))
    for k in range(5):
        assert tracker.step(k * 100 * MS, [_m(7, 7, n_sensors=2)]) == []  # two rays: maybe a ghost
    assert tracker.tracks == []
    tracker.step(600 * MS, [_m(1, 1)])
    [(_, track)] = tracker.step(700 * MS, [_m(1, 1, n_sensors=2)])
    assert track.track_id == 1 and track.hits == 2
    assert tracker.step(800 * MS, [_m(7, 7, n_sensors=2)], birth_min_sensors=2) == [] and len(tracker.tracks) == 2
