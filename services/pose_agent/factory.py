"""Build the configured pose source (all parsing and opening of devices happens here, at start-up)."""

from __future__ import annotations

import math
import time
from pathlib import Path

from doanet.common.config import ConfigError
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.scene import Scene, load_scene
from doanet.services.pose_agent.board import Board, parse_board_pose, parse_board_size
from doanet.services.pose_agent.board_source import CheckerboardSource
from doanet.services.pose_agent.camera import CameraFileError, CameraModel, kinect_rgb_camera, load_camera
from doanet.services.pose_agent.config import PoseAgentConfig
from doanet.services.pose_agent.extrinsics import parse_extrinsics
from doanet.services.pose_agent.frames import FolderFrames, FrameSource, FrameSourceError, SimFrames, VideoFrames
from doanet.services.pose_agent.render import RenderNoise
from doanet.services.pose_agent.slam import SlamStreamSource, TumReplaySource, load_tum
from doanet.services.pose_agent.sources import PoseSource, SceneSource, StaticSource, static_pose


def make_source(cfg: PoseAgentConfig, counters: Counters | None = None) -> PoseSource:
    """The pose source ``cfg.source`` names; a ``ConfigError`` naming the key if it cannot be built."""
    if cfg.source == "static":
        return StaticSource(cfg.sensor_ids, static_pose(cfg.position_m, cfg.yaw_deg))
    if cfg.source == "scene":
        return SceneSource(load_scene(cfg.scene, cfg.scene_epoch_ns), cfg.robot_id, cfg.position_noise_m,
                           math.radians(cfg.yaw_noise_deg), None if cfg.seed < 0 else cfg.seed)
    scene = load_scene(cfg.scene, cfg.scene_epoch_ns) if cfg.scene else None
    extrinsics = sensor_extrinsics(cfg, scene)
    if cfg.source == "checkerboard":
        camera = camera_model(cfg)
        frames = make_frames(cfg, camera, extrinsics, scene)
        return CheckerboardSource(frames, board_of(cfg), camera, board_pose_of(cfg), extrinsics, counters)
    yaw_sigma = math.radians(cfg.slam_yaw_sigma_deg)
    if cfg.source == "tum":
        try:
            trajectory = load_tum(cfg.tum_file)
        except ValueError as exc:
            raise ConfigError(f"config key 'tum_file': {exc}") from None
        return TumReplaySource(trajectory, extrinsics, time.time_ns(), cfg.slam_position_sigma_m, yaw_sigma,
                               cfg.tum_speed, cfg.tum_loop, cfg.tum_rebase)
    return SlamStreamSource(extrinsics, cfg.slam_position_sigma_m, yaw_sigma, cfg.slam_timeout_s)


def board_of(cfg: PoseAgentConfig) -> Board:
    cols, rows = parse_board_size(cfg.board)
    return Board(cols, rows, cfg.square_m)


def board_pose_of(cfg: PoseAgentConfig) -> Pose:
    return parse_board_pose(cfg.board_pose)


def sensor_extrinsics(cfg: PoseAgentConfig, scene: Scene | None) -> dict[str, Pose]:
    """``{sensor: T_ref_sensor}``; sensors are ``sensor_ids``, else the scene robot's sensors."""
    sensor_ids = cfg.sensor_ids
    if not sensor_ids and scene is not None:
        sensor_ids = tuple(s.sensor_id for s in scene.robot(cfg.robot_id).sensors)
    extrinsics = parse_extrinsics(sensor_ids, cfg.extrinsic, cfg.extrinsics)
    if not extrinsics:
        raise ConfigError(f"config key 'sensor_ids': source={cfg.source} needs the robot's DOA sensors "
                          f"(sensor_ids, extrinsics SENSOR=SPEC, or a scene with robot {cfg.robot_id!r})")
    return extrinsics


def camera_model(cfg: PoseAgentConfig) -> CameraModel:
    if not cfg.camera:
        if cfg.frames != "sim":
            raise ConfigError("config key 'camera': a real camera needs its intrinsics YAML (OpenCV calibration)")
        return kinect_rgb_camera()
    try:
        return load_camera(cfg.camera)
    except CameraFileError as exc:
        raise ConfigError(f"config key 'camera': {exc}") from None


def make_frames(cfg: PoseAgentConfig, camera: CameraModel, extrinsics: dict[str, Pose],
                scene: Scene | None) -> FrameSource:
    """Frames from simulation, a camera index, a folder, or a device/video path."""
    try:
        if cfg.frames == "sim":
            return sim_frames(cfg, camera, extrinsics, scene)
        if cfg.frames.isdigit():
            return VideoFrames(int(cfg.frames))
        if Path(cfg.frames).is_dir():
            return FolderFrames(cfg.frames, cfg.loop_frames)
        return VideoFrames(cfg.frames)
    except FrameSourceError as exc:
        raise ConfigError(f"config key 'frames': {exc}") from None


def sim_frames(cfg: PoseAgentConfig, camera: CameraModel, extrinsics: dict[str, Pose],
               scene: Scene | None) -> SimFrames:
    """Renders what the camera sees as the scene robot moves: ``T_world_cam = T_world_sensor ∘ T_cam_sensor⁻¹``.

    The camera is located through the first sensor's extrinsic, so the agent, if right, recovers the scene's
    true sensor poses.
    """
    if scene is None:
        raise ConfigError("config key 'scene': frames=sim needs a scene whose robot moves in front of the board")
    sensor_id, T_cam_sensor = next(iter(extrinsics.items()))
    scene.sensor(sensor_id)  # a sensor the scene does not know stops start-up here
    T_sensor_cam = T_cam_sensor.inverse()

    def truth(t_ns: int) -> Pose:
        return scene.sensor_pose(sensor_id, t_ns).compose(T_sensor_cam)

    return SimFrames(board_of(cfg), camera, board_pose_of(cfg), truth,
                     RenderNoise(cfg.sim_blur_px, cfg.sim_noise_gray), None if cfg.seed < 0 else cfg.seed)
