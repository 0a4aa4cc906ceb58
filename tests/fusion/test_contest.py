"""Held tracks: a position that rests on another source's bearing is not published (issue 11's start-up slide).

The ``two_sources`` demo's geometry: kinect-e and kinect-s almost in line with the walker W (their rays cross
at 12 deg), kinect-w and the rover hearing only the radio B. Three rays (e, s and the rover's of B) make the
walker's track, placed along the e / s line by the rover's bearing alone; kinect-w's free bearing crosses
that bearing at B scan after scan.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from doanet.common.counters import Counters
from doanet.common.geometry import Pose, world_point_to_bearing, wrap_angle
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.services.fusion.contest import HOLD_SCANS, Contest, contested_points, locates, pivotal
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.observations import Bearings, Observation
from doanet.services.fusion.tracking import TrackerSettings
from tests.fusion.scenario import T0_NS

W = np.array([5.5, 1.6, 1.0])
B = np.array([2.5, 3.6, 1.0])
SIGMA = math.radians(4.0)


def _sensors(t_s: float) -> dict[str, tuple[Pose, np.ndarray]]:
    """Each sensor's pose and the source it hears; the rover walks east at 1 m/s from 3 s on."""
    rover_x = 1.0 + max(0.0, t_s - 3.0)
    return {"e": (Pose.from_xy_yaw(7.7, 4.5, math.radians(200), 1.0), W),
            "s": (Pose.from_xy_yaw(4.0, 0.3, math.radians(90), 1.0), W),
            "w": (Pose.from_xy_yaw(0.3, 2.5, 0.0, 1.0), B),
            "r": (Pose.from_xy_yaw(rover_x, 5.5, math.radians(-90), 1.0), B)}


def _run(settings: TrackerSettings, seed: int) -> tuple[list[SourceEstimates], Fusion]:
    rng = np.random.default_rng(seed)
    fusion = Fusion(FusionSettings("lab", tracker=settings), Counters(logging.getLogger("test_contest")))
    out = []
    for k in range(60):
        t_ns = T0_NS + k * 100_000_000
        sensors = _sensors(k / 10)
        for name, (pose, _) in sensors.items():
            fusion.on_pose(SensorPose(name, k, t_ns, pose.position_m, pose.orientation_xyzw, 0.0, 0.0, "static"))
        for name, (pose, source) in sensors.items():
            az = float(wrap_angle(world_point_to_bearing(pose, source)[0] + rng.normal(0.0, math.radians(2.0))))
            fusion.on_doa(DoaFrame(name, k, t_ns, (Detection(az),), SIGMA), t_ns)
        out += [e.estimates for e in fusion.poll(None)]
    return out + [e.estimates for e in fusion.flush()], fusion


def _far(out: list[SourceEstimates], from_s: float) -> int:
    """Estimates from ``from_s`` on more than 1 m from both sources."""
    return sum(min(np.linalg.norm(np.array(s.position_m[:2]) - p[:2]) for p in (W, B)) > 1.0
               for m in out if (m.t_ns - T0_NS) / 1e9 >= from_s for s in m.sources)


def test_a_track_placed_by_another_sources_bearing_is_held_not_published() -> None:
    for seed in (1, 2, 3):
        out, fusion = _run(TrackerSettings(), seed)
        assert _far(out, 0.5) == 0, f"seed {seed}: published a position it does not have"
        assert fusion.counters.snapshot()["held"] > 30
        # the same input without holding: the walker's track is published 1-2 m off, sliding as the rover walks
        plain, _ = _run(TrackerSettings(hold_contested=False), seed)
        assert _far(plain, 0.5) > 20


def _bearings(t_s: float, sensors: list[str]) -> Bearings:
    """Noise-free bearings of ``sensors`` at ``t_s``, one detection each."""
    poses = _sensors(t_s)
    at = [np.asarray(poses[n][0].position_m, dtype=float) for n in sensors]
    obs = tuple(Observation(n, 0, p, SIGMA, 0.0) for n, p in zip(sensors, at, strict=True))
    az = [math.atan2(poses[n][1][1] - p[1], poses[n][1][0] - p[0]) for n, p in zip(sensors, at, strict=True)]
    return Bearings(obs, np.arange(len(sensors)), np.zeros(len(sensors), dtype=np.intp), np.array(az), None)


def _meet(a: np.ndarray, u: np.ndarray, b: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where the lines a + t u and b + s v meet (2-D)."""
    t, _ = np.linalg.solve(np.column_stack([u, -v]), b - a)
    return np.asarray(a + t * u, dtype=float)


def test_the_rovers_bearing_alone_places_the_track_and_kinect_w_crosses_it_at_the_radio() -> None:
    bearings = _bearings(0.0, ["e", "s", "r", "w"])
    e, s, r, w = 0, 1, 2, 3
    # the track's place: from W towards where the rover's ray of B meets kinect-e's ray of W, 0.35 m off
    sensor = {n: np.asarray(_sensors(0.0)[n][0].position_m[:2]) for n in "er"}
    meet = _meet(sensor["e"], W[:2] - sensor["e"], sensor["r"], B[:2] - sensor["r"])
    on_line = W[:2] + 0.3 * (meet - W[:2])
    assert pivotal(bearings, [e, s, r], on_line) == [r]
    assert not locates(bearings, [e, s], on_line) and locates(bearings, [e, s, r], on_line)
    points = contested_points(bearings, [e, s, r], [w], on_line)
    assert len(points) == 1 and np.linalg.norm(points[0] - B[:2]) < 0.05
    assert contested_points(bearings, [e, s, r], [], on_line) == []
    # kinect-e hearing B too: a sensor that hears the track does not contest it (its other detections are
    # as likely its own source's reflections)
    e_of_b = math.atan2(B[1] - 4.5, B[0] - 7.7)
    also_e = Bearings(bearings.observations, np.array([0, 0, 1, 2, 3]), np.array([0, 1, 0, 0, 0]),
                      np.insert(bearings.azimuth_rad, 1, e_of_b), None)  # rows: e, e (of B), s, r, w
    assert contested_points(also_e, [0, 2, 3], [1], on_line) == []
    assert len(contested_points(also_e, [2, 3], [1], on_line)) == 1


def test_a_contest_holds_at_one_point_and_lets_go_when_a_scan_locates_the_track() -> None:
    c = Contest()
    here, there = np.array([2.5, 3.6]), np.array([6.0, 0.0])
    for _ in range(HOLD_SCANS - 1):
        c.update([here], located=True)
    assert not c.held
    c.update([there], located=True)  # a crossing elsewhere (clutter) starts the count again
    assert c.scans == 1
    for _ in range(HOLD_SCANS):
        c.update([here + 0.1], located=True)
    assert c.held
    c.update([], located=False)  # no crossing, but nor do this scan's bearings locate the track: still held
    assert c.held
    c.update([], located=True)
    assert not c.held
