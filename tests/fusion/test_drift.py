"""Adrift tracks: a track that slides along a direction its bearings do not see is held, not published.

The ``two_sources`` demo at 18-21 s (seeds 4, 6, 8-10): kinect-w and the rover hear the radio B, the rover
walking along the north wall across the far end of kinect-w's ray through B, its bearings of B
biased by 12 deg; kinect-s heard B until 2 s and then stops. Where the two rays cross slides along
kinect-w's ray as the rover walks, and the track with it.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from doanet.common.counters import Counters
from doanet.common.geometry import Pose, world_point_to_bearing, wrap_angle
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.drift import DRIFT_M, Drift
from doanet.services.fusion.tracking import TrackerSettings
from tests.fusion.scenario import T0_NS

B = np.array([2.5, 3.6, 1.0])
SIGMA = math.radians(4.0)
BIAS = math.radians(12.0)


def _sensors(t_s: float) -> dict[str, tuple[Pose, bool, float]]:
    """Each sensor's pose, whether it hears B, and its bias (rad); the rover walks west at 0.25 m/s and is on
    kinect-w's ray through B at 2 s."""
    return {"w": (Pose.from_xy_yaw(0.3, 2.5, 0.0, 1.0), True, 0.0),
            "s": (Pose.from_xy_yaw(4.0, 0.3, math.radians(90), 1.0), t_s < 2.0, 0.0),
            "r": (Pose.from_xy_yaw(6.8 - 0.25 * t_s, 5.5, math.radians(-90), 1.0), True, BIAS)}


def _run(settings: TrackerSettings, seed: int) -> tuple[list[SourceEstimates], Fusion]:
    rng = np.random.default_rng(seed)
    fusion = Fusion(FusionSettings("lab", tracker=settings), Counters(logging.getLogger("test_drift")))
    out = []
    for k in range(40):
        t_ns = T0_NS + k * 100_000_000
        sensors = _sensors(k / 10)
        for name, (pose, _, _) in sensors.items():
            fusion.on_pose(SensorPose(name, k, t_ns, pose.position_m, pose.orientation_xyzw, 0.0, 0.0, "static"))
        for name, (pose, hears, bias) in sensors.items():
            az = world_point_to_bearing(pose, B)[0] + bias + rng.normal(0.0, math.radians(2.0))
            dets = (Detection(float(wrap_angle(az))),) if hears else ()
            fusion.on_doa(DoaFrame(name, k, t_ns, dets, SIGMA), t_ns)
        out += [e.estimates for e in fusion.poll(None)]
    return out + [e.estimates for e in fusion.flush()], fusion


def _far(out: list[SourceEstimates]) -> int:
    return sum(np.linalg.norm(np.array(s.position_m[:2]) - B[:2]) > 1.0 for m in out for s in m.sources)


def test_a_track_sliding_along_a_ray_it_is_not_located_on_is_held() -> None:
    for seed in (1, 2, 3):
        plain, _ = _run(TrackerSettings(hold_adrift=False), seed)
        assert _far(plain) > 5, f"seed {seed}: the scene no longer slides"
        out, fusion = _run(TrackerSettings(), seed)
        assert _far(out) == 0, f"seed {seed}: published a position its bearings do not give"
        assert sum(len(m.sources) for m in out) > 10  # located (with kinect-s) it was published
        assert fusion.counters.snapshot()["held"] > 5


def test_drift_counts_only_motion_along_the_loose_directions() -> None:
    along, across = np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])
    d = Drift()
    d.update(np.array([2.0, 3.0]), np.zeros((2, 0)))  # located: the anchor
    d.update(np.array([2.0, 3.0 + 3 * DRIFT_M]), along)  # moved across the loose direction: the bearings saw it
    assert not d.held
    d.update(np.array([2.0 + 1.1 * DRIFT_M, 3.0]), along)
    assert d.held
    d.update(np.array([2.0, 3.0]), across)  # held until a scan locates the track, wherever it is
    assert d.held
    d.update(np.array([2.5, 3.0]), np.zeros((2, 0)))
    assert not d.held and np.allclose(d.anchor_m, [2.5, 3.0])
