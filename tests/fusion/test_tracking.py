"""Track-oriented fusion on simulated bearings: ghosts, crossings, coasting, 2-D and 3-D, mirror hypotheses.

Each test drives ``Fusion`` with ``tests.fusion.scenario`` (noise, misses, clutter) exactly as the service does.
"""

import numpy as np

from doanet.services.fusion.tracking import TrackerSettings
from tests.fusion.scenario import Scenario, facing, ring, run, summarize

A, B, GHOST = (2.0, 5.0), (6.0, 5.0), (4.0, 2.0)
# s0 and s2 see A and the ghost point on one line, s1 sees B and the ghost on one line: three bearings of
# two sources cross at GHOST, consistent at three of four sensors; only s3 sees it is not a source.
GHOST_SENSORS = facing([(5.6, -0.4), (2.4, -0.4), (0.4, 7.4), (4.0, 8.5)], (4.0, 4.0))


def _errors(out, truths, dims=2):  # type: ignore[no-untyped-def]
    """Per published source: (track id, index of the nearest truth, distance to it)."""
    rows = []
    for msg, truth in zip(out, truths, strict=True):
        for s in msg.sources:
            err = np.linalg.norm(truth[:, :dims] - np.asarray(s.position_m[:dims]), axis=1)
            rows.append((s.track_id, int(np.argmin(err)), float(err.min())))
    return rows


def test_ghost_scene_keeps_two_tracks_and_never_publishes_the_crossing() -> None:
    sc = Scenario(GHOST_SENSORS, [[*A, 1.0], [*B, 1.0]], [[0, 0, 0], [0, 0, 0]], sigma_deg=2.0,
                  clutter_per_scan=0.3, duration_s=4.0)
    for seed in (1, 2):
        out, truths, fusion = run(sc, seed)
        rows = _errors(out, truths)
        tracks = {tid: {src for t, src, _ in rows if t == tid} for tid, _, _ in rows}
        assert sorted(tracks) == [1, 2] and sorted(tracks.values(), key=min) == [{0}, {1}]
        assert max(err for _, _, err in rows) < 0.6, "every published position is a true source"
        ghost = [s for m in out for s in m.sources if np.hypot(s.position_m[0] - 4, s.position_m[1] - 2) < 1]
        assert ghost == [] and fusion.tracker.confirmed == 2


def test_crossing_sources_keep_their_ids() -> None:
    # 1 m/s on crossing paths; they pass 0.5 m apart (people do not walk through each other)
    sc = Scenario(ring(5), [[1.5, 1.5, 1.0], [2.3, 7.0, 1.0]], [[0.9, 0.6, 0], [0.9, -0.6, 0]], duration_s=9.0)
    for seed in (1, 2):
        out, truths, _ = run(sc, seed)
        summary = summarize(out, truths, 2)
        assert summary.track_ids == 2 and summary.id_switches == 0 and summary.false_estimates == 0
        assert summary.ospa < 0.3
        rows = _errors(out, truths)
        assert {tid: {s for t, s, _ in rows if t == tid} for tid, _, _ in rows} in ({1: {0}, 2: {1}}, {1: {1}, 2: {0}})


def test_a_silent_source_is_published_as_coasting_until_deleted_with_the_same_id() -> None:
    sc = Scenario(ring(4), [[5.0, 4.0, 1.0]], [[0.0, 0.0, 0.0]], clutter_per_scan=0.0, duration_s=5.0,
                  silent_s=(2.0, 2.8), settings={"tracker": TrackerSettings(delete_after_ns=2_000_000_000)})
    out, _, fusion = run(sc, 3)
    flags = [(m.t_ns, s.track_id, s.coasting, s.covariance_m2[0]) for m in out for s in m.sources]
    coasting = [f for f in flags if f[2]]
    assert {f[1] for f in flags} == {1}, "one id all along: the silence does not end the track"
    assert 6 <= len(coasting) <= 9, "published every scan of the 0.8 s silence, flagged"
    variances = [f[3] for f in coasting]
    assert variances == sorted(variances) and variances[-1] > 2 * variances[0], "covariance grows while coasting"
    assert not flags[-1][2] and fusion.tracker.deleted == 0
    gone = Scenario(ring(4), [[5.0, 4.0, 1.0]], [[0.0, 0.0, 0.0]], clutter_per_scan=0.0, duration_s=6.0,
                    silent_s=(2.0, 6.0))
    out, _, fusion = run(gone, 3)
    last = max(m.t_ns for m in out)
    assert fusion.tracker.deleted == 1 and fusion.tracker.tracks == []
    assert (last - out[0].t_ns) / 1e9 < 2.0 + 2.3, "deleted about delete_after_s into the silence"


def test_three_dimensional_tracks_from_azimuth_and_elevation() -> None:
    sc = Scenario(ring(5, heights_m=(0.5, 2.2)), [[3.0, 3.0, 1.6], [7.0, 5.0, 1.1]],
                  [[0.5, 0.2, 0.0], [-0.4, 0.1, 0.0]], dims=3, duration_s=6.0)
    out, truths, _ = run(sc, 4)
    summary = summarize(out, truths, 3)
    assert summary.track_ids == 2 and summary.id_switches == 0 and summary.false_estimates == 0
    errors = [e for _, _, e in _errors(out, truths, 3)]
    assert np.mean(errors) < 0.3 and max(errors) < 1.0


def test_mirror_ambiguity_is_resolved_by_the_other_sensors() -> None:
    # horizontal planar arrays: each reports +el or -el at random; the mirror pair is one detection
    sc = Scenario(ring(5, heights_m=(0.5, 2.2)), [[4.0, 4.0, 1.7]], [[0.3, 0.2, 0.0]], dims=3, duration_s=5.0,
                  ambiguity="mirror", clutter_per_scan=0.2)
    out, truths, _ = run(sc, 5)
    summary = summarize(out, truths, 3)
    assert summary.track_ids == 1 and summary.false_estimates == 0
    errors = [e for _, _, e in _errors(out, truths, 3)]
    assert np.median(errors) < 0.3
