"""Encounters: two tracks within ``TrackerSettings.encounter_m`` take the PDA mixture's mean (``sequential``).

Issue 11's three-source row lost on ID switches: sources 0.8-1 m apart at 5 deg bearing noise share their
bearings, the combined update pulled both tracks to the middle, and they left the encounter swapped.
"""

import math

import numpy as np

from doanet.common.messages import SourceEstimates
from doanet.services.fusion.tracking import Track, Tracker, TrackerSettings
from tests.fusion.scenario import T0_NS, Scenario, ring, run

CLOSEST_M, CROSSING_DEG, CLOSEST_S = 0.8, 30.0, 5.0


def _crossing(settings: TrackerSettings) -> Scenario:
    """Two sources at 1 m/s crossing at 30 deg, 0.8 m apart at their closest (t = 5 s), 5 deg noise."""
    half = math.radians(CROSSING_DEG) / 2
    v = np.array([[math.cos(half), math.sin(half)], [math.cos(half), -math.sin(half)]])
    at_closest = np.array([[5.5 + CLOSEST_M / 2, 4.5], [5.5 - CLOSEST_M / 2, 4.5]])  # apart across their motion
    starts = at_closest - CLOSEST_S * v
    return Scenario(ring(5), [[*p, 1.0] for p in starts], [[*u, 0.0] for u in v], sigma_deg=5.0,
                    duration_s=9.0, settings={"tracker": settings})


def _ids_at(out: list[SourceEstimates], truths: list[np.ndarray], t_s: float) -> tuple[int, ...]:
    """Per source, the id of the published track nearest to it at ``t_s``."""
    for msg, truth in zip(out, truths, strict=True):
        if abs((msg.t_ns - T0_NS) / 1e9 - t_s) < 0.05:
            pos = np.array([s.position_m[:2] for s in msg.sources])
            return tuple(msg.sources[int(np.argmin(np.linalg.norm(pos - p[:2], axis=1)))].track_id for p in truth)
    raise AssertionError(f"nothing published at {t_s} s")


def _kept(settings: TrackerSettings, seed: int) -> bool:
    out, truths, _ = run(_crossing(settings), seed)
    before, after = _ids_at(out, truths, 2.5), _ids_at(out, truths, 8.5)
    assert len(set(before)) == 2 and len(set(after)) == 2, "one track per source before and after"
    return before == after


def test_sources_crossing_0_8_m_apart_keep_their_ids() -> None:
    # Seeds on which the combined update swaps them (of seeds 0-15: 3 swap without, 1 with).
    for seed in (3, 15):
        assert not _kept(TrackerSettings(encounter_m=0.0), seed), "the combined update swaps them here"
        assert _kept(TrackerSettings(), seed)


def test_only_confirmed_tracks_close_to_each_other_take_the_mixture() -> None:
    tracks = [Track(np.array([x, 0.0, 0.0, 0.0]), np.eye(4), 0, 0, track_id=tid)
              for x, tid in ((0.0, 1), (0.9, 2), (3.0, 3), (3.5, 0))]
    for settings, expected in ((TrackerSettings(), [True, True, False, False]),
                               (TrackerSettings(encounter_m=0.0), [False] * 4),
                               (TrackerSettings(encounter_m=0.0, mixture_update=True), [True] * 4)):
        tracker = Tracker(settings)
        tracker.tracks = tracks
        assert tracker._mixed() == expected, "a tentative neighbour is no encounter"
