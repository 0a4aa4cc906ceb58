"""OSPA and CLEAR-MOT identity scoring of benchmarks/tracking_metrics.py on hand-made runs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.tracking_metrics import Scan, ospa, score


def test_ospa_known_values() -> None:
    truth = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert ospa(truth, truth.copy()) == 0.0
    assert ospa(np.zeros((0, 2)), np.zeros((0, 2))) == 0.0
    assert ospa(truth, np.zeros((0, 2))) == 2.0
    # one estimate 0.3 m off, the other source missed: sqrt((0.09 + 4) / 2)
    assert ospa(truth, np.array([[0.3, 0.0]])) == pytest.approx(math.sqrt(4.09 / 2))
    # both 0.3 and 0.4 m off, matched optimally (not crosswise): sqrt((0.09 + 0.16) / 2)
    assert ospa(truth, np.array([[10.0, 0.4], [0.3, 0.0]])) == pytest.approx(math.sqrt(0.125))
    # an error beyond the cut-off counts as c
    assert ospa(truth[:1], np.array([[5.0, 0.0]])) == 2.0


def _scan(t: float, truth: list[list[float]], ids: list[int], est: list[list[float]]) -> Scan:
    return Scan(t, tuple(range(len(truth))), np.array(truth, dtype=float).reshape(-1, 2), tuple(ids),
                np.array(est, dtype=float).reshape(-1, 2))


def test_crossing_swap_counts_two_switches() -> None:
    # two truths cross at x = 0; the tracker swaps its labels after the crossing
    scans = [_scan(0.0, [[-1, 0], [1, 0]], [7, 8], [[-1, 0.1], [1, 0.1]]),
             _scan(0.1, [[-0.1, 0], [0.1, 0]], [7, 8], [[-0.1, 0.1], [0.1, 0.1]]),
             _scan(0.2, [[1, 0], [-1, 0]], [7, 8], [[-1, 0.1], [1, 0.1]])]
    r = score(scans)
    assert r["id_switches"] == 2
    assert r["track_breaks"] == 0
    assert r["false_tracks"] == 0
    assert r["rmse_m"] == pytest.approx(0.1)


def test_kept_correspondence_is_not_a_switch_when_another_track_is_closer() -> None:
    # a duplicate track (9) comes closer to truth 0 while track 7 stays within c: no switch (CLEAR-MOT keeps 7)
    scans = [_scan(0.0, [[0, 0]], [7], [[0.5, 0]]),
             _scan(0.1, [[0, 0]], [7, 9], [[0.5, 0], [0.05, 0]]),
             _scan(0.2, [[0, 0]], [7, 9], [[0.5, 0], [0.05, 0]])]
    r = score(scans)
    assert r["id_switches"] == 0
    assert r["false_tracks"] == 1
    assert r["track_ids"] == 2


def test_breaks_false_tracks_and_confirmation_time() -> None:
    scans = [_scan(0.0, [[0, 0]], [], []),
             _scan(0.1, [[0, 0]], [], []),
             _scan(0.2, [[0, 0]], [3], [[0.2, 0]]),
             _scan(0.3, [[0, 0]], [5], [[6.0, 0]]),        # source lost, a far false track published
             _scan(0.4, [[0, 0]], [3, 5], [[0.2, 0], [6.0, 0]])]
    r = score(scans)
    assert r["track_breaks"] == 1
    assert r["id_switches"] == 0
    assert r["false_tracks"] == 1
    assert r["time_to_confirm_s"] == pytest.approx(0.2)
    assert r["ospa_per_scan"] == [2.0, 2.0, 0.2, 2.0, 1.4213]
    assert r["never_confirmed"] == 0
