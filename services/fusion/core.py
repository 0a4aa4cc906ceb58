"""The fusion handler: poses and DOAs in, ``SourceEstimates`` out. No zenoh in here.

It is driven by pushing data in (``on_doa``, ``on_pose``) and asking for what
is ready (``poll(now_ns)``), so tests call it directly and the service shell
only wires zenoh to it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from common.counters import Counters
from common.geometry import direction_from_angles
from common.localization import Method, localize
from common.messages import DoaFrame, SensorPose, SourceEstimate, SourceEstimates
from services.fusion.grouping import Grouper
from services.fusion.poses import PoseHistory

log = logging.getLogger("doanet.fusion")


@dataclass(frozen=True)
class FusionSettings:
    site: str
    method: Method = "ml"
    window_ns: int = 60_000_000
    latency_ns: int = 150_000_000
    pose_tolerance_ns: int = 200_000_000
    min_sensors: int = 2


@dataclass(frozen=True)
class Bearing:
    """One sensor's world-frame bearing at a group's instant."""

    sensor_id: str
    position_m: np.ndarray  # (3,)
    azimuth_rad: float  # world frame
    sigma_rad: float
    position_sigma_m: float


class Fusion:
    """Groups DOAs by time, looks up each sensor's pose at the DOA's time, localizes."""

    def __init__(self, settings: FusionSettings, counters: Counters) -> None:
        self.settings = settings
        self.counters = counters
        self.poses = PoseHistory(settings.pose_tolerance_ns)
        self.grouper = Grouper(settings.window_ns, settings.latency_ns)
        self._seq = 0

    def on_pose(self, msg: SensorPose) -> None:
        self.counters.inc("poses")
        self.poses.add(msg)

    def on_doa(self, frame: DoaFrame) -> None:
        self.counters.inc("doas")
        if not self.grouper.add(frame):
            self.counters.inc("late")

    def poll(self, now_ns: int) -> list[SourceEstimates]:
        out = []
        for group in self.grouper.pop_ready(now_ns):
            self.counters.inc("groups")
            estimates = self._localize_group(group)
            if estimates is not None:
                out.append(estimates)
        return out

    def _bearing(self, frame: DoaFrame) -> Bearing | None:
        if not frame.detections:
            return None
        pose = self.poses.at(frame.sensor_id, frame.t_ns)
        if pose is None:
            self.counters.inc("stale_pose")
            return None
        best = max(frame.detections, key=lambda d: (d.score, d.power_db))
        world_dir = pose.pose.rotation.apply(direction_from_angles(best.azimuth_rad, best.elevation_rad))
        return Bearing(frame.sensor_id, np.asarray(pose.pose.position_m), float(np.arctan2(world_dir[1],
                       world_dir[0])), frame.sigma_rad, pose.position_sigma_m)

    def _localize_group(self, group: list[DoaFrame]) -> SourceEstimates | None:
        bearings = [b for b in (self._bearing(f) for f in group) if b is not None]
        if len(bearings) < self.settings.min_sensors:
            self.counters.inc("groups_too_small")
            return None
        positions = np.array([b.position_m for b in bearings])
        est = localize(positions[:, :2], np.array([b.azimuth_rad for b in bearings]),
                       np.array([b.sigma_rad for b in bearings]), method=self.settings.method,
                       position_sigma_m=np.array([b.position_sigma_m for b in bearings]))
        if not est.ok:
            self.counters.inc("localize_failed")
            self.counters.reject(f"localize:{est.reason}", group[0].sensor_id, est.reason)
            return None
        self.counters.inc("used", len(bearings))
        self.counters.inc("estimates")
        self._seq += 1
        cov = np.zeros((3, 3))
        cov[:2, :2] = est.covariance_m2
        z = float(positions[:, 2].mean())
        source = SourceEstimate(
            track_id=1, position_m=(float(est.position_m[0]), float(est.position_m[1]), z),
            covariance_m2=tuple(float(c) for c in cov.ravel()), sensor_ids=tuple(b.sensor_id for b in bearings),
            n_sensors=len(bearings), residual_rms_rad=float(est.residual_rms_rad), score=1.0,
        )
        return SourceEstimates(self.settings.site, self._seq, min(f.t_ns for f in group), 2,
                               self.settings.method, (source,))
