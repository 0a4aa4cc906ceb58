"""World-frame bearings of a group of DOA frames: each sensor's pose at its frame's time applied to every detection.

A ``front_back`` detection (a linear array, DESIGN.md "Frames") is a mirror pair: azimuth ``a`` and
``pi - a`` in the sensor frame are equally likely, so it becomes two hypotheses of the same detection;
the association keeps at most one of them. The whole group is converted in one vectorised step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import direction_from_angles, rotation_matrices
from doanet.common.messages import DoaFrame
from doanet.services.fusion.poses import PoseAt

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Observation:
    """One sensor at one instant: position (3,) in m, bearing sigma (frame's and pose yaw's) in rad."""

    sensor_id: str
    t_ns: int
    position_m: FloatArray
    sigma_rad: float
    position_sigma_m: float


@dataclass(frozen=True)
class Bearings:
    """Every bearing hypothesis of a group, rows grouped by observation (sensor) and ordered by detection.

    obs, det : (H,) observation index and detection index (within its frame) of each hypothesis.
    azimuth_rad : (H,) world azimuths; elevation_rad : (H,) world elevations (None in 2-D).
    """

    observations: tuple[Observation, ...]
    obs: IntArray
    det: IntArray
    azimuth_rad: FloatArray
    elevation_rad: FloatArray | None

    def __len__(self) -> int:
        return int(self.obs.shape[0])


def _rows(frames: list[DoaFrame]) -> tuple[IntArray, IntArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Per detection: observation, detection index, sensor-frame azimuth and elevation, front_back flag."""
    obs, det, az, el, amb = [], [], [], [], []
    for o, frame in enumerate(frames):
        for d, detection in enumerate(frame.detections):
            obs.append(o)
            det.append(d)
            az.append(detection.azimuth_rad)
            el.append(detection.elevation_rad or 0.0)
            amb.append(frame.ambiguity == "front_back")
    return (np.array(obs, dtype=np.intp), np.array(det, dtype=np.intp), np.array(az, dtype=float),
            np.array(el, dtype=float), np.array(amb, dtype=bool))


def observe_all(items: list[tuple[DoaFrame, PoseAt]], dims: int) -> Bearings:
    """The world-frame bearings of every frame seen from its pose (``T_world_sensor`` at the frame's time).

    In 3-D every detection must carry an elevation (the caller checks ``has_elevation``).
    """
    frames = [f for f, _ in items]
    obs, det, az, el, amb = _rows(frames)
    mirror = amb & (np.abs(np.abs(az) - math.pi / 2) > 1e-9)  # a bearing on the array's axis is its own mirror
    obs, det = np.concatenate([obs, obs[mirror]]), np.concatenate([det, det[mirror]])
    az, el = np.concatenate([az, math.pi - az[mirror]]), np.concatenate([el, el[mirror]])
    order = np.lexsort((np.arange(len(obs)), det, obs))  # by sensor, then detection: mirror after original
    obs, det, az, el = obs[order], det[order], az[order], el[order]
    quats = np.array([p.pose.orientation_xyzw for _, p in items], dtype=float).reshape(-1, 4)
    local = direction_from_angles(az, el)
    world = np.einsum("hij,hj->hi", rotation_matrices(quats)[obs], local) if len(obs) else local
    observations = tuple(
        Observation(f.sensor_id, f.t_ns, np.asarray(p.pose.position_m, dtype=float),
                    math.hypot(f.sigma_rad, p.yaw_sigma_rad), p.position_sigma_m) for f, p in items)
    elevation = np.arctan2(world[:, 2], np.hypot(world[:, 0], world[:, 1])) if dims == 3 else None
    return Bearings(observations, obs, det, np.arctan2(world[:, 1], world[:, 0]), elevation)


def has_elevation(frame: DoaFrame) -> bool:
    return all(d.elevation_rad is not None for d in frame.detections)
