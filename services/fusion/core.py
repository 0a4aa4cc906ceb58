"""The fusion handler: poses and DOAs in, ``SourceEstimates`` out. No zenoh, no clock in here.

It is driven by pushing data in (``on_doa``, ``on_pose``, ``sensor_gone``) and asking for what is ready
(``poll(now_ns)``), so tests call it directly and the service shell only wires zenoh to it. Every decision
depends on message times only (``now_ns`` is used for the idle timeout alone), so the same messages give
the same estimates: that is what makes a replay reproduce a live run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from doanet.common.counters import Counters, guarded
from doanet.common.localization import Method
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimate, SourceEstimates
from doanet.services.fusion.association import AssociationSettings, Located, associate
from doanet.services.fusion.grouping import Group, Grouper
from doanet.services.fusion.observations import Bearings, Observation, has_elevation, observe_all
from doanet.services.fusion.poses import PoseAt, PoseHistory
from doanet.services.fusion.tracking import Tracker, TrackerSettings

log = logging.getLogger("doanet.fusion")


@dataclass(frozen=True)
class FusionSettings:
    """Everything the fusion decides with; times in ns. ``track=False`` publishes raw per-group estimates."""

    site: str
    method: Method = "ml"
    window_ns: int = 60_000_000
    latency_ns: int = 150_000_000
    pose_tolerance_ns: int = 200_000_000
    min_sensors: int = 2
    dims: int = 2
    timeout_ns: int = 300_000_000
    sensor_timeout_ns: int = 2_000_000_000
    gate_sigma: float = 3.0
    max_sources: int = 8
    track: bool = True
    tracker: TrackerSettings = field(default_factory=TrackerSettings)
    localize_options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Emission:
    """One message to publish, and the wall-clock arrival of the last DOA that went into it (ns)."""

    estimates: SourceEstimates
    last_arrival_ns: int
    closed_by: str


class Fusion:
    """Groups DOAs by time, looks up each sensor's pose at the DOA's time, associates, localizes, tracks."""

    def __init__(self, settings: FusionSettings, counters: Counters) -> None:
        self.settings = settings
        self.counters = counters
        self.poses = PoseHistory(settings.pose_tolerance_ns)
        self.grouper = Grouper(settings.window_ns, settings.latency_ns, settings.timeout_ns,
                               settings.sensor_timeout_ns, self.poses.settled, settings.min_sensors,
                               settings.pose_tolerance_ns)
        self.association = AssociationSettings(settings.dims, settings.method, settings.min_sensors,
                                               settings.gate_sigma, settings.max_sources,
                                               options=dict(settings.localize_options))
        self.tracker = Tracker(TrackerSettings(**{**settings.tracker.__dict__, "dims": settings.dims}),
                               self.association)
        self._seq = 0

    def on_pose(self, msg: SensorPose) -> None:
        self.counters.inc("poses")
        self.poses.add(msg)

    def on_doa(self, frame: DoaFrame, arrival_ns: int = 0) -> None:
        self.counters.inc("doas")
        status = self.grouper.add(frame, arrival_ns)
        if status != "ok":
            self.counters.inc(status)

    def sensor_gone(self, sensor_id: str) -> None:
        self.counters.inc("sensors_gone")
        self.grouper.sensor_gone(sensor_id)

    def forget(self, sensor_id: str) -> None:
        """Drop every per-sensor state of ``sensor_id`` (it expired); its queued frames stay in their groups."""
        self.poses.forget(sensor_id)
        self.grouper.forget(sensor_id)

    def poll(self, now_ns: int | None = None) -> list[Emission]:
        """Process every group that is ready; ``now_ns`` (wall clock) only when the caller's inbox is empty."""
        return self._process(self.grouper.pop_ready(now_ns))

    def flush(self) -> list[Emission]:
        """Process every pending group (end of input)."""
        return self._process(self.grouper.flush())

    def _process(self, groups: list[Group]) -> list[Emission]:
        out = []
        for group in groups:
            self.counters.inc("groups")
            self.counters.inc(f"closed_{group.closed_by}")
            msg = guarded(self.counters, "fuse", self._fuse, group)  # skipped; the next groups still come out
            if msg is not None:
                out.append(Emission(msg, group.last_arrival_ns, group.closed_by))
        return out

    def _posed(self, frame: DoaFrame) -> tuple[DoaFrame, PoseAt] | None:
        if not frame.detections:
            return None
        if self.settings.dims == 3 and not has_elevation(frame):
            self.counters.reject("no_elevation", frame.sensor_id, "dims=3 needs every detection's elevation")
            return None
        pose = self.poses.at(frame.sensor_id, frame.t_ns)
        if pose is None:
            self.counters.inc("stale_pose")
            return None
        return frame, pose

    def _fuse(self, group: Group) -> SourceEstimates | None:
        bearings = observe_all([p for p in (self._posed(f) for f in group.frames) if p is not None],
                               self.settings.dims)
        sources = self._tracked(group.t0_ns, bearings) if self.settings.track else self._located(bearings)
        if not sources:
            return None
        self.counters.inc("estimates")
        self.counters.inc("sources", len(sources))
        self._seq += 1
        return SourceEstimates(self.settings.site, self._seq, group.t0_ns, self.settings.dims,
                               self.settings.method, tuple(sources))

    def _tracked(self, t_ns: int, bearings: Bearings) -> list[SourceEstimate]:
        """Tracks claim the bearings, births come from the rest; every confirmed track, coasting or not."""
        need = min(self.tracker.settings.birth_min_sensors, max(2, self.grouper.live_count()))
        tracks = self.tracker.step(t_ns, bearings, need)
        self.counters.inc("held", sum(tr.held for tr in tracks))
        tracks = [tr for tr in tracks if not tr.held]  # a position the bearings do not give is not published
        self.counters.inc("used", sum(len(tr.rows) for tr in tracks))
        self.counters.inc("coasting", sum(tr.coasting for tr in tracks))
        n_obs = max(1, len(bearings.observations))
        out = []
        for tr in tracks:
            ids = tuple([bearings.observations[o].sensor_id for o in bearings.obs[tr.rows].tolist()])
            pos = _padded(tr.position_m, tr.height_m)
            out.append(SourceEstimate(tr.track_id, pos, _cov9(tr.covariance_m2), ids, len(ids),
                                      tr.residual_rms_rad if ids else 0.0, len(ids) / n_obs, tr.coasting))
        return out

    def _located(self, bearings: Bearings) -> list[SourceEstimate]:
        """Untracked: every group's sources as the multi-source localizer finds them (track_id 0)."""
        located = associate(bearings, self.association)
        if not located:
            self.counters.inc("groups_without_source")
        self.counters.inc("used", sum(len(loc.members) for loc in located))
        return [self._source(loc, bearings.observations) for loc in located]

    def _source(self, loc: Located, observations: tuple[Observation, ...]) -> SourceEstimate:
        members = [observations[o] for o, _ in loc.members]
        height = float(np.mean([o.position_m[2] for o in members]))
        return SourceEstimate(
            track_id=0, position_m=_padded(np.asarray(loc.estimate.position_m), height),
            covariance_m2=_cov9(np.asarray(loc.estimate.covariance_m2)),
            sensor_ids=tuple(o.sensor_id for o in members), n_sensors=len(members),
            residual_rms_rad=float(loc.estimate.residual_rms_rad), score=len(members) / max(1, len(observations)),
        )


def _padded(position_m: np.ndarray, height_m: float) -> tuple[float, float, float]:
    """A 2-D position with the height of the sensors that saw it (3-D positions as they are)."""
    p = [float(v) for v in position_m]
    return (p[0], p[1], p[2] if len(p) > 2 else height_m)


def _cov9(covariance_m2: np.ndarray) -> tuple[float, ...]:
    """(d, d) covariance as the row-major 3x3 of the message (zeros where 2-D has nothing to say)."""
    d = covariance_m2.shape[0]
    cov = np.zeros((3, 3))
    cov[:d, :d] = covariance_m2
    return tuple(float(c) for c in cov.ravel())
