"""The motion half of the pipeline benchmark: does a robot moving at 1 m/s localize as well as a static one?

Same room, same source, same sensors; one robot walks back and forth along the north wall at 1 m/s
and publishes its pose at 30 Hz (the fusion interpolates it at each DOA's time). The static case puts
that robot, standing still, at positions spread evenly along the same path, so both cases see the
same geometries. Raw per-group estimates (no tracker) are compared, in-process (no zenoh).
"""

from __future__ import annotations

import logging

import numpy as np

from benchmarks.pipeline_scene import scene_messages
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.messages import DoaFrame
from doanet.common.scene import RobotSpec, Scene, SensorSpec, SourceSpec, Trajectory, Waypoint
from doanet.services.fusion.core import Fusion, FusionSettings

SPEED_M_S = 1.0
PATH_X_M = (1.0, 5.0)
PATH_Y_M = 4.6


def room(rover: Trajectory) -> Scene:
    """Two fixed Kinects, the rover (circular array) on ``rover``, one source sounding all the time."""
    def fixed(rid: str, x: float, y: float, yaw_deg: float, array: str = "kinect") -> RobotSpec:
        sensor = SensorSpec(rid, array, np.radians(5.0), Pose.from_xy_yaw(0.0, 0.0, 0.0, 1.0))
        return RobotSpec(rid, Trajectory((Waypoint(0.0, (x, y, 0.0), np.radians(yaw_deg)),)), (sensor,))
    rover_sensor = SensorSpec("rover", "respeaker_4mic", np.radians(5.0), Pose.from_xy_yaw(0.0, 0.0, 0.0, 1.0))
    source = SourceSpec("speaker", Trajectory((Waypoint(0.0, (3.2, 2.2, 1.0)),)), ())
    leg = (PATH_X_M[1] - PATH_X_M[0]) / SPEED_M_S
    robots = (fixed("kinect-sw", 0.3, 0.3, 40.0), fixed("kinect-se", 5.7, 0.3, 140.0),
              RobotSpec("rover", rover, (rover_sensor,)))
    return Scene("motion", (6.0, 5.0, 3.0), 2 * leg, 0.3, (source,), robots)


def walking() -> Trajectory:
    leg = (PATH_X_M[1] - PATH_X_M[0]) / SPEED_M_S
    a, b = (PATH_X_M[0], PATH_Y_M, 0.0), (PATH_X_M[1], PATH_Y_M, 0.0)
    yaw = np.radians(-90.0)
    return Trajectory((Waypoint(0.0, a, yaw), Waypoint(leg, b, yaw), Waypoint(2 * leg, a, yaw)))


def standing(x_m: float) -> Trajectory:
    return Trajectory((Waypoint(0.0, (x_m, PATH_Y_M, 0.0), np.radians(-90.0)),))


def errors(scene: Scene, duration_s: float, seed: int, pose_rate_hz: float = 30.0) -> list[float]:
    """Raw estimate errors (m) of the fusion over ``duration_s`` of the scene."""
    fusion = Fusion(FusionSettings("bench", track=False), Counters(logging.getLogger("bench")))
    out = []
    for m in scene_messages(scene, 0, duration_s, seed=seed, pose_rate_hz=pose_rate_hz):
        if isinstance(m.message, DoaFrame):
            fusion.on_doa(m.message, m.arrival_ns)
        else:
            fusion.on_pose(m.message)
        out += fusion.poll(None)
    truth = scene.sources[0].trajectory.position_at(0.0)[:2]
    return [float(np.linalg.norm(np.subtract(s.position_m[:2], truth)))
            for e in out + fusion.flush() for s in e.estimates.sources]


def compare(moving_s: float = 64.0, positions: int = 32, seed: int = 1) -> dict[str, float | int]:
    """Mean error moving vs static over the same path; ``ratio`` is the target (<= 1.10)."""
    moving = errors(room(walking()), moving_s, seed)
    static: list[float] = []
    per_position = moving_s / positions
    for k, x in enumerate(np.linspace(*PATH_X_M, positions)):
        static += errors(room(standing(float(x))), per_position, seed + 1 + k)
    return {"moving_mean_error_m": round(float(np.mean(moving)), 4),
            "static_mean_error_m": round(float(np.mean(static)), 4),
            "ratio": round(float(np.mean(moving) / np.mean(static)), 4),
            "moving_estimates": len(moving), "static_estimates": len(static),
            "speed_m_s": SPEED_M_S, "pose_rate_hz": 30.0}
