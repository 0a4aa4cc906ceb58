"""Settings of ``doanet pose-agent`` (light to import: ``--help`` reads them without numpy or OpenCV)."""

from __future__ import annotations

from dataclasses import dataclass

from doanet.common import keys
from doanet.common.config import ConfigError, ServiceConfig, require, setting

SOURCES = ("static", "scene", "checkerboard", "slam", "tum")
# T_world_board, 'x y z facing_yaw_deg' (board.parse_board_pose): here, not in board.py, to keep this light.
DEFAULT_BOARD_POSE = "0 0 1.5 -90"


@dataclass(frozen=True)
class PoseAgentConfig(ServiceConfig):
    robot_id: str = setting("robot", "robot whose sensors this agent publishes poses for")
    source: str = setting("scene", "pose source: static, scene, checkerboard, slam or tum")
    rate_hz: float = setting(20.0, "poses published per second per sensor (checkerboard: frames read per second)")
    scene: str = setting("", "scene file (source=scene; checkerboard with frames=sim)")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    position_noise_m: float = setting(0.0, "source=scene: Gaussian position noise sigma")
    yaw_noise_deg: float = setting(0.0, "source=scene: Gaussian yaw noise sigma")
    sensor_ids: tuple[str, ...] = setting((), "the robot's DOA sensors (static: at the robot pose; others: "
                                              "through their extrinsic; default: the scene robot's)")
    position_m: tuple[float, ...] = setting((0.0, 0.0, 0.0), "source=static: robot position x,y,z")
    yaw_deg: float = setting(0.0, "source=static: robot heading")
    seed: int = setting(-1, "noise seed (-1: random)")
    extrinsic: str = setting("kinect", "T_ref_sensor of every sensor: kinect (appendix A.6.1 hark_to_rgb), "
                                       "optical, identity, 'x y z qx qy qz qw' or 'x y z yaw pitch roll'")
    extrinsics: tuple[str, ...] = setting((), "per-sensor extrinsic SENSOR=SPEC, overriding 'extrinsic'")
    frames: str = setting("sim", "checkerboard frames: sim, a camera index (0), a device/video path or a folder")
    camera: str = setting("", "camera intrinsics, OpenCV calibration YAML (frames=sim: Kinect RGB 640x480)")
    board: str = setting("9x6", "checkerboard inner corners COLSxROWS (one odd, one even)")
    square_m: float = setting(0.1, "checkerboard square size in metres")
    board_pose: str = setting(DEFAULT_BOARD_POSE, "T_world_board: 'x y z facing_yaw_deg' (an upright board) "
                                                  "or 'x y z qx qy qz qw'")
    loop_frames: bool = setting(False, "frames=folder: start again after the last image")
    sim_blur_px: float = setting(0.8, "frames=sim: Gaussian blur sigma in pixels")
    sim_noise_gray: float = setting(2.0, "frames=sim: pixel noise sigma in grey levels")
    slam_robot: str = setting("", "source=slam: robot id in doanet/{site}/slam/{robot} (default robot_id)")
    slam_timeout_s: float = setting(1.0, "source=slam: stream declared lost after this long without a pose")
    slam_position_sigma_m: float = setting(0.02, "slam/tum: position sigma when the stream gives none")
    slam_yaw_sigma_deg: float = setting(0.5, "slam/tum: yaw sigma when the stream gives none")
    tum_file: str = setting("", "source=tum: TUM RGB-D trajectory (timestamp tx ty tz qx qy qz qw)")
    tum_speed: float = setting(1.0, "source=tum: replay speed factor")
    tum_loop: bool = setting(False, "source=tum: start again at the end")
    tum_rebase: bool = setting(True, "source=tum: stamp poses with replay time (false: the file's stamps)")

    def validate(self) -> None:
        super().validate()
        require(self.source in SOURCES, "source", f"must be one of {', '.join(SOURCES)}")
        require(0 < self.rate_hz <= 1000, "rate_hz", "must be in (0, 1000]")
        require(self.source != "scene" or bool(self.scene), "scene", "source=scene needs a scene file")
        require(self.source != "static" or bool(self.sensor_ids), "sensor_ids", "source=static needs sensors")
        require(len(self.position_m) in (2, 3), "position_m", "must be x,y or x,y,z")
        require(self.position_noise_m >= 0 and self.yaw_noise_deg >= 0, "position_noise_m", "must be >= 0")
        require(self.source != "tum" or bool(self.tum_file), "tum_file", "source=tum needs a trajectory file")
        require(self.tum_speed > 0 and self.slam_timeout_s > 0, "tum_speed/slam_timeout_s", "must be > 0")
        require(self.slam_position_sigma_m >= 0 and self.slam_yaw_sigma_deg >= 0, "slam_position_sigma_m",
                "sigmas must be >= 0")
        require(self.sim_blur_px >= 0 and self.sim_noise_gray >= 0, "sim_blur_px", "must be >= 0")
        require(not self.slam_robot or keys.is_valid_id(self.slam_robot), "slam_robot", "not a valid id")
        for key, check in (("board", self._check_board), ("board_pose", self._check_board_pose),
                           ("extrinsic", self._check_extrinsics)):
            try:
                check()
            except ValueError as exc:
                require(False, key, str(exc))

    # The parsers (numpy, scipy) are imported when a config is checked, not when --help is printed.
    def _check_board(self) -> None:
        from doanet.services.pose_agent.board import Board, parse_board_size

        Board(*parse_board_size(self.board), self.square_m)

    def _check_board_pose(self) -> None:
        from doanet.services.pose_agent.board import parse_board_pose

        parse_board_pose(self.board_pose)

    def _check_extrinsics(self) -> None:
        from doanet.services.pose_agent.extrinsics import parse_extrinsics

        parse_extrinsics(self.sensor_ids, self.extrinsic, self.extrinsics)


@dataclass(frozen=True)
class PoseAnalyzeConfig(ServiceConfig):
    image: str = setting("", "image of the checkerboard", positional=True)
    board: str = setting("9x6", "inner corners COLSxROWS")
    square_m: float = setting(0.1, "square size in metres")
    camera: str = setting("", "camera intrinsics, OpenCV calibration YAML")
    board_pose: str = setting(DEFAULT_BOARD_POSE, "T_world_board: 'x y z facing_yaw_deg' or 'x y z qx qy qz qw'")
    extrinsic: str = setting("kinect", "T_cam_sensor of the DOA sensor (kinect: appendix A.6.1 hark_to_rgb)")

    def validate(self) -> None:
        super().validate()
        require(bool(self.image), "image", "give the image to analyse")
        require(bool(self.camera), "camera", "give the camera intrinsics YAML (--camera CAMERA.yaml)")
        from doanet.services.pose_agent.board import Board, parse_board_pose, parse_board_size
        from doanet.services.pose_agent.extrinsics import parse_extrinsic

        try:
            Board(*parse_board_size(self.board), self.square_m)
            parse_board_pose(self.board_pose)
            parse_extrinsic(self.extrinsic)
        except ValueError as exc:
            raise ConfigError(f"config key 'board' / 'board_pose' / 'extrinsic': {exc}") from None
