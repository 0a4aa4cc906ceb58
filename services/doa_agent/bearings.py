"""The geometric DOA simulator: true bearings from the scene plus the sensor's Gaussian noise.

No audio: for every source sounding at the block's time it computes the
sensor-frame azimuth (and elevation) from the sensor's true pose and adds noise
of the sensor's sigma. A linear array cannot tell front from back, so its
azimuth is folded into the front half-plane, as the real array would report.
It is what load tests and fusion tests run on.
"""

from __future__ import annotations

import math

import numpy as np

from doanet.common.geometry import world_point_to_bearing, wrap_angle
from doanet.common.messages import Ambiguity, Detection
from doanet.common.scene import Scene


def fold_front(azimuth_rad: float) -> float:
    """Mirror a bearing behind a linear array (|az| > pi/2) to the front: az -> pi - az."""
    if abs(azimuth_rad) <= math.pi / 2:
        return azimuth_rad
    return float(wrap_angle(math.pi - azimuth_rad))


class BearingSimulator:
    """Noisy detections of the scene's active sources for one sensor."""

    def __init__(self, scene: Scene, sensor_id: str, sigma_rad: float, ambiguity: Ambiguity = "none",
                 with_elevation: bool = False, detection_prob: float = 1.0, seed: int | None = None) -> None:
        scene.sensor(sensor_id)  # an unknown sensor stops here
        self._scene = scene
        self._sensor_id = sensor_id
        self.ambiguity = ambiguity
        self.sigma_rad = sigma_rad
        self._with_elevation = with_elevation
        self._detection_prob = detection_prob
        self._rng = np.random.default_rng(seed)

    def detect(self, t_ns: int) -> tuple[Detection, ...]:
        pose = self._scene.sensor_pose(self._sensor_id, t_ns)
        out = []
        for _, position in self._scene.active_sources(t_ns):
            if self._rng.random() >= self._detection_prob:
                continue
            az, el, _ = world_point_to_bearing(pose, position)
            az = float(wrap_angle(az + self._rng.normal(0.0, self.sigma_rad)))
            if self.ambiguity == "front_back":
                az = fold_front(az)
            elev = float(np.clip(el + self._rng.normal(0.0, self.sigma_rad), -math.pi / 2, math.pi / 2))
            out.append(Detection(az, elev if self._with_elevation else None, power_db=60.0, score=1.0))
        return tuple(out)
