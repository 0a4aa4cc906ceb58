"""Re-identification: a source whose track was lost and who is found again where they were keeps the id."""

from __future__ import annotations

import logging
import math

import numpy as np

from doanet.common.counters import Counters
from doanet.common.geometry import world_point_to_bearing, wrap_angle
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.reid import Reidentifier, Steady
from doanet.services.fusion.tracking import TrackerSettings
from tests.fusion.scenario import T0_NS, ring

A = np.array([3.0, 4.5, 1.0])
B = np.array([8.0, 3.0, 1.0])


def _run(settings: TrackerSettings, seed: int) -> list[SourceEstimates]:
    """A speaks 0-1.5 s and from 3 s on; B speaks 1.5-3 s (every sensor hears who speaks, 2 deg noise).

    While B speaks the sensors hear something every scan and A's track is not among it: it is deleted
    (``drop_after_scans``), and A is born again when A speaks again.
    """
    rng = np.random.default_rng(seed)
    sensors = ring(5)
    fusion = Fusion(FusionSettings("lab", tracker=settings), Counters(logging.getLogger("test_reid")))
    out = []
    for k in range(50):
        t_ns = T0_NS + k * 100_000_000
        speaker = B if 15 <= k < 30 else A
        for name, pose in sensors.items():
            fusion.on_pose(SensorPose(name, k, t_ns, pose.position_m, pose.orientation_xyzw, 0.0, 0.0, "static"))
        for name, pose in sensors.items():
            az, _, _ = world_point_to_bearing(pose, speaker)
            det = Detection(float(wrap_angle(az + rng.normal(0.0, math.radians(2.0)))))
            fusion.on_doa(DoaFrame(name, k, t_ns, (det,), math.radians(2.0)), t_ns)
        out += [e.estimates for e in fusion.poll(None)]
    return out + [e.estimates for e in fusion.flush()]


def _ids_near(out: list[SourceEstimates], point: np.ndarray, from_s: float = 0.0, to_s: float = 99.0) -> set[int]:
    """Ids of the tracks seen (not coasting) within 0.5 m of ``point`` between ``from_s`` and ``to_s``."""
    return {s.track_id for m in out for s in m.sources
            if from_s <= (m.t_ns - T0_NS) / 1e9 < to_s and not s.coasting
            and np.linalg.norm(np.array(s.position_m[:2]) - point[:2]) < 0.5}


def test_a_source_found_again_where_its_track_was_lost_keeps_its_id() -> None:
    for seed in (1, 2):
        out = _run(TrackerSettings(), seed)
        before, after = _ids_near(out, A, 0.0, 1.5), _ids_near(out, A, 3.0)
        assert len(_ids_near(out, B, 1.5, 3.0)) == 1 and len(before) == 1
        assert after == before, f"seed {seed}: A's ids after the gap {after}, before {before}"
        # without re-identification the same input gives A a second id: the test can fail
        plain = _run(TrackerSettings(reid_window_ns=0), seed)
        assert len(_ids_near(plain, A)) == 2


def _point(x: float, y: float, t_s: float, sigma_m: float = 0.1) -> Steady:
    return Steady(np.array([x, y]), sigma_m**2 * np.eye(2), int(t_s * 1e9))


def test_reach_window_and_a_live_track_nearer_decide_who_inherits() -> None:
    reid = Reidentifier(window_ns=2_000_000_000, walk_m_s=1.0)
    trail = [_point(0.0, 0.0, 0.0), _point(3.0, 0.0, 1.0)]  # it ran off from (0, 0) to (3, 0)
    reid.lose(7, trail, int(1.0e9))
    no_live = np.zeros((0, 2))
    # 2 s after the trail's start: within 0.3 + 2 m of (0, 0), though 3 m from where it was deleted
    assert reid.inherit(np.array([1.9, -0.5]), int(2.0e9), np.array([[9.0, 9.0]])) == 7
    assert reid.inherit(np.array([1.9, -0.5]), int(2.0e9), no_live) == 0, "each lost id is handed out once"
    reid.lose(8, [_point(0.0, 0.0, 0.0)], 0)
    assert reid.inherit(np.array([0.0, 2.5]), int(1.0e9), no_live) == 0, "out of reach (1.3 m in 1 s)"
    assert reid.inherit(np.array([0.0, 1.0]), int(1.0e9), np.array([[0.2, 0.0]])) == 0, \
        "a live track nearer to where it was is its source"
    assert reid.inherit(np.array([0.0, 1.0]), int(2.5e9), no_live) == 0, "lost too long ago"
