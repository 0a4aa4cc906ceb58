"""Re-acquisition: a source back where its confirmed track was just lost is confirmed on two sensors' bearings.

The ``two_sources`` demo, seed 6 at 20-30 s: after the radio's track is deleted, kinect-w and the rover
hear the radio every scan and kinect-s or kinect-e every other one. A birth needs three sensors, and so
does each of the 3 of 4 scans that confirm it: the radio's new tentative track never made it, and the radio
went untracked for the last 10 s (on seed 102 it was confirmed 2.5 s later, past the 2 s re-identification
window, under a new id). Here B falls silent long enough for its track to be deleted and then speaks again,
heard by w and r every scan and by s every other scan.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from doanet.common.counters import Counters
from doanet.common.geometry import Pose, world_point_to_bearing, wrap_angle
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.reid import Reidentifier, Steady
from doanet.services.fusion.tracking import TrackerSettings
from tests.fusion.scenario import T0_NS

B = np.array([2.5, 3.6, 1.0])
SIGMA = math.radians(4.0)
W_S = {"w": Pose.from_xy_yaw(0.3, 2.5, 0.0, 1.0), "s": Pose.from_xy_yaw(4.0, 0.3, math.radians(90), 1.0)}
QUIET_S = (2.0, 4.3)


def _hears(name: str, k: int) -> bool:
    """Scan ``k`` (10 Hz): B is silent during ``QUIET_S``; after it, s hears it every other scan."""
    t_s = k / 10
    if QUIET_S[0] <= t_s < QUIET_S[1]:
        return False
    return name != "s" or t_s < QUIET_S[0] or k % 2 == 0


def _run(settings: TrackerSettings, seed: int, rover_x: float = 2.0) -> list[SourceEstimates]:
    """The run with the rover at (``rover_x``, 5.5): at 2 its ray crosses kinect-w's at 63 deg at B, at 5 at 10."""
    sensors = {**W_S, "r": Pose.from_xy_yaw(rover_x, 5.5, math.radians(-90), 1.0)}
    rng = np.random.default_rng(seed)
    fusion = Fusion(FusionSettings("lab", tracker=settings), Counters(logging.getLogger("test_reacquire")))
    out = []
    for k in range(70):
        t_ns = T0_NS + k * 100_000_000
        for name, pose in sensors.items():
            fusion.on_pose(SensorPose(name, k, t_ns, pose.position_m, pose.orientation_xyzw, 0.0, 0.0, "static"))
        for name, pose in sensors.items():
            az = world_point_to_bearing(pose, B)[0] + rng.normal(0.0, math.radians(2.0))
            dets = (Detection(float(wrap_angle(az))),) if _hears(name, k) else ()
            fusion.on_doa(DoaFrame(name, k, t_ns, dets, SIGMA), t_ns)
        out += [e.estimates for e in fusion.poll(None)]
    return out + [e.estimates for e in fusion.flush()]


def _ids_after(out: list[SourceEstimates], from_s: float, to_s: float = math.inf) -> list[int]:
    return [s.track_id for m in out if from_s <= (m.t_ns - T0_NS) / 1e9 < to_s for s in m.sources]


def test_a_source_back_where_its_track_was_lost_is_confirmed_on_two_sensors_under_its_id() -> None:
    for seed in (1, 2, 3):
        out = _run(TrackerSettings(), seed)
        first = set(_ids_after(out, 0.0, QUIET_S[0]))
        assert len(first) == 1, f"seed {seed}: B was not tracked before it fell silent"
        back = _ids_after(out, QUIET_S[1])
        assert len(back) > 15 and set(back) == first, f"seed {seed}: B back under ids {set(back)}"
        # without re-acquisition the new track never gets its three-sensor scans
        assert _ids_after(_run(TrackerSettings(reacquire=False), seed), QUIET_S[1]) == []
        # nor on two near-parallel rays, which leave it loose along them
        assert _ids_after(_run(TrackerSettings(), seed, rover_x=5.0), QUIET_S[1]) == []


def test_near_lost_allows_only_the_walk_since_the_loss() -> None:
    reid = Reidentifier(window_ns=2_000_000_000, walk_m_s=1.0)
    cov = 0.01 * np.eye(2)  # 3 sigma 0.3 m
    reid.lose(4, [Steady(np.array([0.0, 0.0]), cov, 0)], int(2.0e9))
    no_live = np.zeros((0, 2))
    at = int(2.5e9)  # 2.5 s after the trail point, 0.5 s after the loss
    assert reid.near_lost(np.array([0.7, 0.0]), at, no_live)
    assert not reid.near_lost(np.array([1.5, 0.0]), at, no_live)
    assert reid.inherit(np.array([1.5, 0.0]), at, no_live) == 4  # an heir all the same (2.5 s of walking)
