"""World-frame bearings of one DOA frame: its sensor's pose at the frame's time applied to every detection.

A ``front_back`` detection (a linear array, DESIGN.md "Frames") is a mirror pair: azimuth ``a`` and
``pi - a`` in the sensor frame are equally likely, so it becomes two hypotheses of the same detection;
the association keeps at most one of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from common.messages import DoaFrame
from services.fusion.poses import PoseAt

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Observation:
    """Every bearing hypothesis of one sensor at one instant, in the world frame.

    position_m : (3,) sensor position, metres (the association uses its first d = 2 or 3 axes).
    azimuth_rad : (H,) world azimuths; elevation_rad : (H,) world elevations (None in 2-D).
    detection : (H,) index into the frame's detections each hypothesis comes from.
    sigma_rad : bearing sigma of the frame combined with the pose's yaw sigma, radians.
    position_sigma_m : per-axis sigma of the sensor position, metres.
    """

    sensor_id: str
    t_ns: int
    position_m: FloatArray
    azimuth_rad: FloatArray
    elevation_rad: FloatArray | None
    detection: NDArray[np.intp]
    sigma_rad: float
    position_sigma_m: float

    @property
    def n_hypotheses(self) -> int:
        return int(self.azimuth_rad.shape[0])


def rotation_matrix(xyzw: tuple[float, float, float, float]) -> FloatArray:
    """3x3 rotation matrix of a unit quaternion (x, y, z, w); cheaper than building a scipy Rotation."""
    x, y, z, w = xyzw
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def sensor_directions(frame: DoaFrame) -> tuple[FloatArray, NDArray[np.intp]]:
    """Sensor-frame unit vectors (H, 3) of every hypothesis and the detection index (H,) of each."""
    az = np.array([d.azimuth_rad for d in frame.detections], dtype=float)
    el = np.array([d.elevation_rad or 0.0 for d in frame.detections], dtype=float)
    index = np.arange(len(frame.detections), dtype=np.intp)
    if frame.ambiguity == "front_back":
        # The mirror through the array's axis (sensor y): a -> pi - a; a bearing on the axis is its own mirror.
        off_axis = np.abs(np.abs(az) - math.pi / 2) > 1e-9
        az = np.concatenate([az, math.pi - az[off_axis]])
        el = np.concatenate([el, el[off_axis]])
        index = np.concatenate([index, index[off_axis]])
    cos_el = np.cos(el)
    return np.stack([cos_el * np.cos(az), cos_el * np.sin(az), np.sin(el)], axis=-1), index


def observe(frame: DoaFrame, pose: PoseAt, dims: int) -> Observation:
    """The world-frame bearings of ``frame`` seen from ``pose`` (``T_world_sensor`` at ``frame.t_ns``).

    In 3-D every detection must carry an elevation (the caller checks ``has_elevation``).
    """
    local, index = sensor_directions(frame)
    world = local @ rotation_matrix(pose.pose.orientation_xyzw).T
    azimuth = np.arctan2(world[:, 1], world[:, 0])
    elevation = np.arctan2(world[:, 2], np.hypot(world[:, 0], world[:, 1])) if dims == 3 else None
    sigma = math.hypot(frame.sigma_rad, pose.yaw_sigma_rad)
    return Observation(frame.sensor_id, frame.t_ns, np.asarray(pose.pose.position_m, dtype=float),
                       azimuth, elevation, index, sigma, pose.position_sigma_m)


def has_elevation(frame: DoaFrame) -> bool:
    return all(d.elevation_rad is not None for d in frame.detections)
