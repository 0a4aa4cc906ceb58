"""Per-sensor pose history, looked up at a DOA's timestamp (never into the future)."""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import Pose, interpolate_pose
from doanet.common.messages import SensorPose

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PoseAt:
    """``T_world_sensor`` at the asked time, with the sigmas of the pose message(s) it came from."""

    pose: Pose
    position_sigma_m: float
    yaw_sigma_rad: float

    @cached_property
    def position_m(self) -> FloatArray:
        """``pose.position_m`` as a read-only (3,) array, made once: a pose serves every DOA of its sensor
        until the next one (ten a second, hundreds of sensors)."""
        position = np.array(self.pose.position_m, dtype=float)
        position.flags.writeable = False
        return position


class PoseHistory:
    """Time-ordered poses of every sensor, kept for ``horizon_ns`` (all times in ns).

    ``at(sensor, t)`` interpolates between the poses that bracket ``t`` (position linear, orientation
    slerp) when they are at most ``gap_ns`` apart; otherwise it takes the nearest pose within
    ``tolerance_ns``; otherwise None. An interpolated pose carries the larger sigma of its two ends.
    """

    def __init__(self, tolerance_ns: int, horizon_ns: int = 10_000_000_000, gap_ns: int = 1_000_000_000):
        self.tolerance_ns = tolerance_ns
        self._horizon_ns = horizon_ns
        self._gap_ns = gap_ns
        self._times: dict[str, list[int]] = {}
        self._poses: dict[str, list[SensorPose]] = {}
        self._at: dict[str, list[PoseAt]] = {}  # each message's PoseAt, made once (a pose serves many DOAs)
        self._settled_until: dict[str, int] = {}  # the latest DOA time no pose still to come can change

    def add(self, msg: SensorPose) -> None:
        times = self._times.setdefault(msg.sensor_id, [])
        poses = self._poses.setdefault(msg.sensor_id, [])
        made = self._at.setdefault(msg.sensor_id, [])
        i = bisect.bisect_right(times, msg.t_ns)
        if i > 0 and times[i - 1] == msg.t_ns:
            poses[i - 1], made[i - 1] = msg, _pose_at(msg)  # a re-sent pose replaces its twin
        else:
            times.insert(i, msg.t_ns)
            poses.insert(i, msg)
            made.insert(i, _pose_at(msg))
            cut = bisect.bisect_left(times, times[-1] - self._horizon_ns)
            if cut:
                del times[:cut], poses[:cut], made[:cut]
        last = poses[-1]
        still = last.source == "static" or (len(poses) > 1 and _same_place(poses[-2], last))
        self._settled_until[msg.sensor_id] = times[-1] + (self.tolerance_ns if still else 0)

    def forget(self, sensor_id: str) -> None:
        self._times.pop(sensor_id, None)
        self._poses.pop(sensor_id, None)
        self._at.pop(sensor_id, None)
        self._settled_until.pop(sensor_id, None)

    def __len__(self) -> int:
        """Sensors with a pose history."""
        return len(self._times)

    def settled(self, sensor_id: str, t_ns: int) -> bool:
        """True when no pose still to come can change ``at(sensor_id, t_ns)``.

        That is when a pose at or after ``t_ns`` is already here, or the sensor is known to stand still
        (its latest pose is ``static``, or equals the one before it) and that pose is within tolerance.
        Kept per sensor as the latest such time when a pose comes (asked for every frame of every group).
        """
        until = self._settled_until.get(sensor_id)
        return until is not None and t_ns <= until

    def at(self, sensor_id: str, t_ns: int) -> PoseAt | None:
        times = self._times.get(sensor_id)
        if not times:
            return None
        poses, made = self._poses[sensor_id], self._at[sensor_id]
        i = bisect.bisect_left(times, t_ns)
        if i < len(times) and times[i] == t_ns:
            return made[i]
        if 0 < i < len(times) and times[i] - times[i - 1] <= self._gap_ns:
            a, b = made[i - 1], made[i]
            still = _same_place(poses[i - 1], poses[i])
            if still and a.position_sigma_m >= b.position_sigma_m and a.yaw_sigma_rad >= b.yaw_sigma_rad:
                return a
            pose = a.pose if still else interpolate_pose(times[i - 1], a.pose, times[i], b.pose, t_ns)
            return PoseAt(pose, max(a.position_sigma_m, b.position_sigma_m), max(a.yaw_sigma_rad, b.yaw_sigma_rad))
        # The nearest pose (the earlier of two as near); after the newest pose is the usual case.
        j = i - 1 if i == len(times) or (i > 0 and t_ns - times[i - 1] <= times[i] - t_ns) else i
        if abs(times[j] - t_ns) > self.tolerance_ns:
            return None
        return made[j]


def _same_place(a: SensorPose, b: SensorPose) -> bool:
    return a.position_m == b.position_m and a.orientation_xyzw == b.orientation_xyzw


def _sigma(value: float | None) -> float:
    return value or 0.0


def _pose_at(msg: SensorPose) -> PoseAt:
    return PoseAt(Pose(msg.position_m, msg.orientation_xyzw), _sigma(msg.position_sigma_m), _sigma(msg.yaw_sigma_rad))
