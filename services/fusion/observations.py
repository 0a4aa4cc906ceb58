"""World-frame bearings of a group of DOA frames: each sensor's pose at its frame's time applied to every detection.

A ``front_back`` detection (a linear array, DESIGN.md "Frames") is a mirror pair: azimuth ``a`` and
``pi - a`` in the sensor frame are equally likely, so it becomes two hypotheses of the same detection;
a ``mirror`` detection (a planar array) likewise, its reflection in the plane of normal ``mirror_normal``.
The association keeps at most one hypothesis of a detection. The whole group is converted in one vectorised step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import direction_from_angles, rotation_matrices, wrap_angle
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

    def starts(self) -> IntArray:
        """(N + 1,) first row of each observation's hypotheses (rows are grouped by observation): observation
        o's rows are ``starts[o]:starts[o + 1]``."""
        return np.asarray(np.searchsorted(self.obs, np.arange(len(self.observations) + 1)), dtype=np.intp)

    @cached_property
    def sensors(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(N, 3) positions, (N,) bearing sigmas and (N,) position sigmas of the observations, read-only and
        made once: the claims, the update and the births all need them (hundreds of sensors per group)."""
        obs = self.observations
        arrays = (np.array([o.position_m for o in obs], dtype=float).reshape(-1, 3),
                  np.array([o.sigma_rad for o in obs], dtype=float),
                  np.array([o.position_sigma_m for o in obs], dtype=float))
        for a in arrays:
            a.flags.writeable = False
        return arrays


_FRONT_BACK_NORMAL = (1.0, 0.0, 0.0)  # a linear array along y: a -> pi - a reflects the x component
_NO_NORMAL = (0.0, 0.0, 0.0)


def _rows(frames: list[DoaFrame]) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Per detection: observation, detection index, sensor-frame unit direction (K, 3), mirror normal (K, 3)."""
    counts, az, el, normals = [], [], [], []
    for frame in frames:  # one pass over hundreds of frames: only what differs per detection is listed per detection
        normals.append(_FRONT_BACK_NORMAL if frame.ambiguity == "front_back" else
                       frame.mirror_normal or _NO_NORMAL if frame.ambiguity == "mirror" else _NO_NORMAL)
        counts.append(len(frame.detections))
        for detection in frame.detections:
            az.append(detection.azimuth_rad)
            el.append(detection.elevation_rad or 0.0)
    n = np.array(counts, dtype=np.intp)
    obs = np.repeat(np.arange(len(frames), dtype=np.intp), n)
    det = np.arange(len(obs), dtype=np.intp) - np.repeat(np.cumsum(n) - n, n)
    local = direction_from_angles(np.array(az, dtype=float), np.array(el, dtype=float)).reshape(-1, 3)
    return obs, det, local, np.repeat(np.array(normals, dtype=float).reshape(-1, 3), n, axis=0)


def _twins(local: FloatArray, normals: FloatArray, dims: int) -> tuple[NDArray[np.bool_], FloatArray]:
    """Which detections have a distinct mirror hypothesis, and the mirrored directions (reflection in the plane).

    A direction in the plane is its own mirror; in 2-D so is a reflection that only changes the elevation.
    """
    along = np.einsum("ki,ki->k", local, normals)
    mirrored = local - 2.0 * along[:, None] * normals
    distinct = np.abs(along) > 1e-9
    if dims == 2:
        distinct &= np.abs(wrap_angle(np.arctan2(mirrored[:, 1], mirrored[:, 0])
                                      - np.arctan2(local[:, 1], local[:, 0]))) > 1e-9
    return distinct, mirrored


def observe_all(items: list[tuple[DoaFrame, PoseAt]], dims: int) -> Bearings:
    """The world-frame bearings of every frame seen from its pose (``T_world_sensor`` at the frame's time).

    In 3-D every detection must carry an elevation (the caller checks ``has_elevation``).
    """
    frames = [f for f, _ in items]
    obs, det, local, normals = _rows(frames)
    twin, mirrored = _twins(local, normals, dims)
    obs, det = np.concatenate([obs, obs[twin]]), np.concatenate([det, det[twin]])
    local = np.concatenate([local, mirrored[twin]])
    order = np.lexsort((np.arange(len(obs)), det, obs))  # by sensor, then detection: mirror after original
    obs, det, local = obs[order], det[order], local[order]
    quats = np.array([p.pose.orientation_xyzw for _, p in items], dtype=float).reshape(-1, 4)
    world = np.einsum("hij,hj->hi", rotation_matrices(quats)[obs], local) if len(obs) else local
    observations = tuple([Observation(f.sensor_id, f.t_ns, p.position_m, math.hypot(f.sigma_rad, p.yaw_sigma_rad),
                                      p.position_sigma_m) for f, p in items])
    elevation = np.arctan2(world[:, 2], np.hypot(world[:, 0], world[:, 1])) if dims == 3 else None
    return Bearings(observations, obs, det, np.arctan2(world[:, 1], world[:, 0]), elevation)


def has_elevation(frame: DoaFrame) -> bool:
    return all(d.elevation_rad is not None for d in frame.detections)
