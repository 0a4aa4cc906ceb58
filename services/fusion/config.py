"""Settings of ``doanet fusion`` (light to import: ``--help`` reads them without numpy or scipy)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

from doanet.common.config import ServiceConfig, require, setting

if TYPE_CHECKING:
    from doanet.common.localization import Method
    from doanet.services.fusion.core import FusionSettings
    from doanet.services.fusion.intake import IntakeSettings

S = 1_000_000_000
# common.localization.METHODS, spelled out so that --help does not import the solvers (a test keeps them equal).
METHODS = ("centroid", "wls", "rwls", "grid", "gp", "gp-fast", "ml")


@dataclass(frozen=True)
class FusionConfig(ServiceConfig):
    method: str = setting("ml", f"localization method: {', '.join(METHODS)}")
    dims: int = setting(2, "2 (x, y) or 3 (x, y, z; needs DOA elevations)")
    window_s: float = setting(0.06, "grouping window: sound travel across the site plus capture jitter")
    latency_s: float = setting(0.15, "how long (message time) to wait for late DOAs beyond the window")
    timeout_s: float = setting(0.3, "idle wall time beyond window+latency after which a group closes anyway")
    pose_tolerance_s: float = setting(0.2, "max distance in time from a DOA to its sensor's nearest pose")
    sensor_timeout_s: float = setting(2.0, "a sensor silent this long (message time) is not waited for")
    future_s: float = setting(1.0, "DOAs and poses stamped further than this ahead of their arrival are rejected")
    max_age_s: float = setting(300.0, "DOAs and poses stamped further than this behind their arrival are rejected; "
                                     "0: no bound (replaying an older recording)")
    max_sensors: int = setting(64, "most sensors one site's fusion keeps state for; further new ids are refused")
    max_detections: int = setting(4, "strongest detections of a DOA frame kept for association (bounds its cost)")
    sensor_expiry_s: float = setting(10.0, "a sensor not heard from this long (fusion's clock) is forgotten")
    clock_max_offset_s: float = setting(0.5, "a sensor whose clock is further off the site's is refused")
    clock_deadband_s: float = setting(0.02, "clock offsets up to this are jitter and not compensated")
    clock_min_frames: int = setting(5, "frames that measure a new sensor's clock before its DOAs are used")
    min_sensors: int = setting(2, "sensors needed for an estimate")
    gate_sigma: float = setting(3.0, "association gate on the normalised bearing residual")
    max_sources: int = setting(8, "most sources located per group")
    range_m: float = setting(10.0, "grid methods: side of the search grid around the WLS solution (range)")
    precision_m: float = setting(0.0, "grid methods: grid spacing (precision_grid); 0: the method's default")
    max_subset_size: int = setting(0, "rwls: largest subset; 0: all sizes")
    track: bool = setting(True, "track sources (Kalman) and publish filtered tracks; false: raw estimates")
    confirm_hits: int = setting(3, "scans of the last max(4, this) that must see a new track to publish it")
    delete_after_s: float = setting(2.0, "a confirmed track not seen this long is deleted (coasting until then)")
    birth_min_sensors: int = setting(3, "sensors an estimate needs to start a track (fewer if fewer are live)")
    accel_sigma_m_s2: float = setting(0.5, "tracker process noise: source acceleration sigma")
    measurement_floor_m: float = setting(0.1, "added in quadrature to a new track's CRB sigma")
    detection_probability: float = setting(0.9, "tracker: chance a sensor hears a source in one scan")
    clutter_per_rad: float = setting(0.08, "tracker: false bearings per sensor and scan, per radian of azimuth")
    max_speed_m_s: float = setting(2.0, "tracker: a track clearly faster than this is no person (a ghost crossing)")
    batch: int = setting(2000, "most inputs handled between two looks at the groups")
    replica: bool = setting(False, "one of several fusion replicas of the site: only the senior live one "
                                   "publishes, the others follow the same input (needs a distinct --service-id)")

    def validate(self) -> None:
        super().validate()
        require(self.method in METHODS, "method", f"must be one of {METHODS}")
        require(self.dims in (2, 3), "dims", "must be 2 or 3")
        require(0 < self.window_s <= 5, "window_s", "must be in (0, 5]")
        require(0 <= self.latency_s <= 10, "latency_s", "must be in [0, 10]")
        require(0 <= self.timeout_s <= 60, "timeout_s", "must be in [0, 60]")
        require(0 < self.pose_tolerance_s <= 60, "pose_tolerance_s", "must be in (0, 60]")
        require(self.sensor_timeout_s > 0 and self.future_s > 0, "sensor_timeout_s/future_s", "must be > 0")
        require(self.min_sensors >= 2, "min_sensors", "must be >= 2")
        require(self.gate_sigma > 0 and self.max_sources >= 1, "gate_sigma/max_sources", "must be > 0 and >= 1")
        require(self.range_m > 0 and self.precision_m >= 0, "range_m/precision_m", "must be > 0 and >= 0")
        require(self.max_subset_size >= 0, "max_subset_size", "must be >= 0")
        require(self.confirm_hits >= 1 and self.delete_after_s > 0, "confirm_hits/delete_after_s", "must be >= 1, > 0")
        require(self.birth_min_sensors >= 2, "birth_min_sensors", "must be >= 2")
        require(min(self.accel_sigma_m_s2, self.measurement_floor_m) >= 0,
                "accel_sigma_m_s2/measurement_floor_m", "must be >= 0")
        require(0 < self.detection_probability < 1, "detection_probability", "must be in (0, 1)")
        require(self.clutter_per_rad > 0, "clutter_per_rad", "must be > 0")
        require(self.max_speed_m_s > 0, "max_speed_m_s", "must be > 0")
        require(self.batch >= 1, "batch", "must be >= 1")
        require(not self.replica or bool(self.service_id), "service_id", "each replica needs its own id")
        require(self.max_age_s >= 0 and self.sensor_expiry_s > 0, "max_age_s/sensor_expiry_s", "must be >= 0, > 0")
        require(self.max_sensors >= 2 and self.max_detections >= 1, "max_sensors/max_detections", "must be >= 2, >= 1")
        require(0 <= self.clock_deadband_s < self.clock_max_offset_s, "clock_deadband_s/clock_max_offset_s",
                "must be 0 <= deadband < max offset")
        require(self.clock_min_frames >= 1, "clock_min_frames", "must be >= 1")

    def intake(self) -> IntakeSettings:
        from doanet.services.fusion.clocks import ClockSettings
        from doanet.services.fusion.intake import IntakeSettings

        clocks = ClockSettings(min_samples=self.clock_min_frames, deadband_ns=int(self.clock_deadband_s * S),
                               max_offset_ns=int(self.clock_max_offset_s * S))
        return IntakeSettings(int(self.future_s * S), int(self.max_age_s * S), self.max_sensors,
                              self.max_detections, int(self.sensor_expiry_s * S), clocks)

    def settings(self) -> FusionSettings:
        from doanet.services.fusion.core import FusionSettings
        from doanet.services.fusion.tracking import TrackerSettings

        tracker = TrackerSettings(self.dims, self.accel_sigma_m_s2, measurement_floor_m=self.measurement_floor_m,
                                  pd=self.detection_probability, clutter_per_rad=self.clutter_per_rad,
                                  birth_min_sensors=self.birth_min_sensors,
                                  confirm_hits=self.confirm_hits,
                                  delete_after_ns=int(self.delete_after_s * S), max_speed_m_s=self.max_speed_m_s)
        options: dict[str, Any] = {"range_m": self.range_m}
        if self.precision_m:
            options["precision_m"] = self.precision_m
        if self.max_subset_size:
            options["max_subset_size"] = self.max_subset_size
        return FusionSettings(
            self.site, cast("Method", self.method), int(self.window_s * S), int(self.latency_s * S),
            int(self.pose_tolerance_s * S), self.min_sensors, self.dims, int(self.timeout_s * S),
            int(self.sensor_timeout_s * S), self.gate_sigma, self.max_sources, self.track, tracker, options)
