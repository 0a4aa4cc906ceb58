"""Track life cycle under what audio DOAs do: coasting through silence, and tracks no person could be.

Driven through ``Fusion`` with ``tests.fusion.scenario`` as the service runs it.
"""

import pytest

from doanet.services.fusion.tracking import TrackerSettings
from tests.fusion.scenario import Scenario, ring, run

NO_LIMITS = TrackerSettings(max_speed_m_s=1e9, coast_velocity_tau_s=1e9)


def _track(out):  # type: ignore[no-untyped-def]
    """(t_s, x_m, coasting, x variance m^2) of every published estimate of the one track in ``out``."""
    t0 = out[0].t_ns
    return [((m.t_ns - t0) / 1e9, s.position_m[0], s.coasting, s.covariance_m2[0]) for m in out for s in m.sources]


def test_a_coasting_track_slows_down_instead_of_running_on() -> None:
    # a speaker walking east at 1 m/s falls silent for a second: where they stopped is unknown, and the
    # old velocity carried on for the whole silence puts the estimate a metre past the last fix
    sc = Scenario(ring(5), [[3.0, 4.5, 1.0]], [[1.0, 0.0, 0.0]], clutter_per_scan=0.0, duration_s=4.0,
                  silent_s=(2.0, 3.0), pd=1.0)
    run_on_m, spread_m2 = {}, {}
    for name, settings in (("decay", TrackerSettings()), ("constant", NO_LIMITS)):
        out, _, fusion = run(Scenario(**{**sc.__dict__, "settings": {"tracker": settings}}), 6)
        assert {s.track_id for m in out for s in m.sources} == {1} and fusion.tracker.deleted == 0
        rows = _track(out)
        last_fix = max(r for r in rows if not r[2] and r[0] < 2.0)
        coasted = [r for r in rows if r[2]]
        assert 9 <= len(coasted) <= 11, "published every scan of the silence, flagged as coasting"
        run_on_m[name] = coasted[-1][1] - last_fix[1]
        spread_m2[name] = coasted[-1][3]
    assert run_on_m["constant"] > 0.9
    # tau = 1 s: after one scan at full speed the position moves by tau (1 - e^-0.9), about 0.7 of it
    assert 0.55 * run_on_m["constant"] < run_on_m["decay"] < 0.8 * run_on_m["constant"]
    assert spread_m2["decay"] == pytest.approx(spread_m2["constant"], rel=1e-6), "covariance grows as before"


def test_a_track_faster_than_a_person_is_deleted() -> None:
    # bearings that cross at a point sliding at 3 m/s (what two sources' rays do as a robot walks past)
    fast = Scenario(ring(5), [[2.0, 4.5, 1.0]], [[3.0, 0.0, 0.0]], clutter_per_scan=0.0, duration_s=3.0)
    out, _, fusion = run(fast, 7)
    assert fusion.tracker.deleted >= 1, "deleted once its speed is clearly above max_speed_m_s"
    out, _, fusion = run(Scenario(**{**fast.__dict__, "settings": {"tracker": NO_LIMITS}}), 7)
    assert fusion.tracker.deleted == 0 and {s.track_id for m in out for s in m.sources} == {1}
    walker = Scenario(ring(5), [[2.0, 4.5, 1.0]], [[1.5, 0.0, 0.0]], clutter_per_scan=0.3, duration_s=5.0)
    for seed in (7, 8):
        out, _, fusion = run(walker, seed)
        assert fusion.tracker.deleted == 0 and {s.track_id for m in out for s in m.sources} == {1}, \
            "a brisk walker (1.5 m/s) is a person"
