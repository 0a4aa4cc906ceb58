"""The messages a scene's robots would publish, generated in-process (no zenoh): for fusion tests and benchmarks.

Each sensor publishes a ``DoaFrame`` on a shared rate grid with the scene's true bearings plus Gaussian
noise of its sigma (a linear ``kinect`` array folds bearings into its front half-plane and says
``front_back``), and each robot publishes the true pose of its sensors at the pose rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from doanet.common.geometry import world_point_to_bearing, wrap_angle
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.common.scene import Scene
from doanet.services.doa_agent.bearings import fold_front

LINEAR = frozenset({"kinect"})
Message = DoaFrame | SensorPose


@dataclass(frozen=True)
class Stamped:
    """A message and the time (ns) it reaches the fusion."""

    arrival_ns: int
    message: Message


def doa_frame(scene: Scene, sensor_id: str, seq: int, t_ns: int, rng: np.random.Generator,
              detection_prob: float = 1.0, with_elevation: bool = False) -> DoaFrame:
    """What ``sensor_id`` hears at ``t_ns``: one noisy detection per sounding source it does not miss."""
    _, spec = scene.sensor(sensor_id)
    pose = scene.sensor_pose(sensor_id, t_ns)
    linear = spec.array in LINEAR
    detections = []
    for _, position in scene.active_sources(t_ns):
        if rng.random() >= detection_prob:
            continue
        az, el, _ = world_point_to_bearing(pose, position)
        az = float(wrap_angle(az + rng.normal(0.0, spec.sigma_rad)))
        elev = float(np.clip(el + rng.normal(0.0, spec.sigma_rad), -math.pi / 2, math.pi / 2))
        detections.append(Detection(fold_front(az) if linear else az, elev if with_elevation else None, 60.0, 1.0))
    return DoaFrame(sensor_id, seq, t_ns, tuple(detections), spec.sigma_rad, "front_back" if linear else "none")


def sensor_pose(scene: Scene, sensor_id: str, seq: int, t_ns: int) -> SensorPose:
    robot, _ = scene.sensor(sensor_id)
    pose = scene.sensor_pose(sensor_id, t_ns)
    fixed = len(robot.trajectory.waypoints) == 1
    return SensorPose(sensor_id, seq, t_ns, pose.position_m, pose.orientation_xyzw, 0.0, 0.0,
                      "static" if fixed else "sim")


def scene_messages(scene: Scene, start_ns: int, duration_s: float, *, doa_rate_hz: float = 10.0,
                   pose_rate_hz: float = 30.0, seed: int = 0, detection_prob: float = 1.0,
                   with_elevation: bool = False, delay_ns: int = 1_000_000) -> list[Stamped]:
    """Every DOA frame and pose of the scene in ``[start_ns, start_ns + duration_s)``, in arrival order.

    Each message arrives ``delay_ns`` after its time stamp; poses run on their own grid, offset by a
    third of a period from the DOA grid so the two do not coincide.
    """
    rng = np.random.default_rng(seed)
    end_ns = start_ns + int(duration_s * 1e9)
    sensors = [s.sensor_id for r in scene.robots for s in r.sensors]
    out: list[Stamped] = []
    doa_period, pose_period = int(1e9 / doa_rate_hz), int(1e9 / pose_rate_hz)
    for k, t in enumerate(range(start_ns, end_ns, doa_period)):
        out.extend(Stamped(t + delay_ns, doa_frame(scene, s, k, t, rng, detection_prob, with_elevation))
                   for s in sensors)
    for k, t in enumerate(range(start_ns + pose_period // 3 - pose_period, end_ns + pose_period, pose_period)):
        out.extend(Stamped(t + delay_ns, sensor_pose(scene, s, k, t)) for s in sensors)
    return sorted(out, key=lambda m: (m.arrival_ns, isinstance(m.message, DoaFrame), m.message.sensor_id))
