"""Where a robot's sensor poses come from, behind one interface (``PoseSource``).

Each source returns, for a wall time, the ``T_world_sensor`` of every DOA sensor
of the robot with the sigma it was measured with and, when it knows it, the
capture time of the measurement. Sources never extrapolate: they say nothing
(return ``[]``) when they have nothing measured. Here: a fixed config pose
(``static``) and the scene's simulated motion (``scene``); the checkerboard source
is in ``board_source``, the SLAM stream and TUM replay in ``slam``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from doanet.common.geometry import Pose
from doanet.common.scene import Scene


@dataclass(frozen=True)
class MeasuredPose:
    """``T_world_sensor`` of one sensor; ``t_ns`` is the measurement's capture time (None: the tick time)."""

    sensor_id: str
    pose: Pose  # T_world_sensor
    position_sigma_m: float
    yaw_sigma_rad: float
    t_ns: int | None = None


class PoseSource(Protocol):
    kind: str

    def poses(self, t_ns: int) -> list[MeasuredPose]: ...


class StaticSource:
    """The same pose for every sensor of the robot, from config."""

    kind = "static"

    def __init__(self, sensor_ids: tuple[str, ...], pose: Pose) -> None:
        self._sensor_ids = sensor_ids
        self._pose = pose

    def poses(self, t_ns: int) -> list[MeasuredPose]:
        return [MeasuredPose(s, self._pose, 0.0, 0.0) for s in self._sensor_ids]


class SceneSource:
    """The robot's true motion in a scene, with Gaussian position and yaw noise added."""

    kind = "sim"

    def __init__(self, scene: Scene, robot_id: str, position_sigma_m: float, yaw_sigma_rad: float,
                 seed: int | None = None) -> None:
        self._scene = scene
        self._robot = scene.robot(robot_id)
        self._pos_sigma = position_sigma_m
        self._yaw_sigma = yaw_sigma_rad
        self._rng = np.random.default_rng(seed)

    def poses(self, t_ns: int) -> list[MeasuredPose]:
        t_s = self._scene.scene_time(t_ns)
        truth = self._robot.pose_at(t_s)
        dx, dy = self._rng.normal(0.0, self._pos_sigma, 2) if self._pos_sigma > 0 else (0.0, 0.0)
        dyaw = float(self._rng.normal(0.0, self._yaw_sigma)) if self._yaw_sigma > 0 else 0.0
        x, y, z = truth.position_m
        noisy = Pose.from_xy_yaw(x + dx, y + dy, truth.yaw_rad + dyaw, z)
        return [MeasuredPose(s.sensor_id, noisy.compose(s.mount), self._pos_sigma, self._yaw_sigma)
                for s in self._robot.sensors]


def static_pose(position_m: tuple[float, ...], yaw_deg: float) -> Pose:
    x, y, z = [*position_m, 0.0, 0.0, 0.0][:3]
    return Pose.from_xy_yaw(x, y, math.radians(yaw_deg), z)
