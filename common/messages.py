"""The three messages doanet puts on the wire, as frozen dataclasses.

Field names and meanings are DESIGN.md's. Every message carries the schema
version ``v``; the codec (``common.codec``) is the only module that turns them
into bytes and back. Angles are in radians, positions in metres, times in
UNIX-epoch nanoseconds from the producer's clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

SCHEMA_VERSION = 1

Ambiguity = Literal["none", "front_back", "mirror"]
PoseSource = Literal["checkerboard", "slam", "static", "sim"]
AMBIGUITIES: tuple[str, ...] = ("none", "front_back", "mirror")
POSE_SOURCES: tuple[str, ...] = ("checkerboard", "slam", "static", "sim")

# Input bounds (issue 12). A microphone array resolves a handful of sources per block (the DOA agent's
# default is 2), so 64 detections leave room for any real array while one frame can no longer carry
# 100,000 of them; a legal frame of 64 detections encodes to about 4.5 KB, so 64 KiB bounds every message
# (a SourceEstimates of 64 sources included) and lets receivers drop larger payloads before decoding.
MAX_DETECTIONS = 64
MAX_PAYLOAD_BYTES = 65_536


@dataclass(frozen=True)
class Detection:
    """One direction of arrival in the sensor frame.

    ``azimuth_rad`` in (-pi, pi] from +x, counter-clockwise about +z;
    ``elevation_rad`` in [-pi/2, pi/2] from the x-y plane (None: the array gives none).
    """

    azimuth_rad: float
    elevation_rad: float | None = None
    power_db: float = 0.0
    score: float = 1.0


@dataclass(frozen=True)
class DoaFrame:
    """What one microphone array heard in one analysed block (0..n detections).

    ``ambiguity``: "front_back" (a linear array along the sensor's y axis: azimuth ``a`` and ``pi - a``
    equally likely) or "mirror" (a planar array: the direction and its reflection in the array's plane,
    whose unit normal in the sensor frame is ``mirror_normal``, equally likely; required with "mirror").
    """

    sensor_id: str
    seq: int
    t_ns: int
    detections: tuple[Detection, ...]
    sigma_rad: float
    ambiguity: Ambiguity = "none"
    mirror_normal: tuple[float, float, float] | None = None
    v: int = SCHEMA_VERSION


@dataclass(frozen=True)
class SensorPose:
    """Pose of a DOA sensor frame in the world frame (``T_world_sensor``) at ``t_ns``."""

    sensor_id: str
    seq: int
    t_ns: int
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    position_sigma_m: float | None = None
    yaw_sigma_rad: float | None = None
    source: PoseSource | None = None
    v: int = SCHEMA_VERSION


@dataclass(frozen=True)
class SourceEstimate:
    """One localized source. ``covariance_m2`` is the row-major 3x3 covariance.

    ``coasting``: the track was not seen at ``t_ns``: it claimed bearings of fewer than two sensors, or
    bearings likelier clutter than a source. Its position is the prediction (corrected by what it claimed)
    and its covariance has grown accordingly; it is published until it is deleted, so ids do not flicker.
    """

    track_id: int
    position_m: tuple[float, float, float]
    covariance_m2: tuple[float, ...]
    sensor_ids: tuple[str, ...]
    n_sensors: int
    residual_rms_rad: float
    score: float
    coasting: bool = False


@dataclass(frozen=True)
class SourceEstimates:
    """Everything the fusion of one site concluded at ``t_ns``."""

    site: str
    seq: int
    t_ns: int
    dims: int
    algorithm: str
    sources: tuple[SourceEstimate, ...] = field(default_factory=tuple)
    v: int = SCHEMA_VERSION


Message = DoaFrame | SensorPose | SourceEstimates
