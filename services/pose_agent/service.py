"""``doanet pose-agent``: publishes the ``SensorPose`` of each DOA sensor of one robot.

Sources: ``static`` (config), ``scene`` (simulated motion), ``checkerboard`` (camera, image folder or
rendered frames; ``solvePnP`` + the camera->sensor extrinsic), ``slam`` (``doanet/{site}/slam/{robot}``)
and ``tum`` (a TUM RGB-D trajectory file). Only measured poses are published, each stamped with its
capture time; a source with nothing measured (board lost, stream stopped) publishes nothing.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode, encode
from doanet.common.config import ServiceConfig, require, setting
from doanet.common.counters import Counters
from doanet.common.messages import SensorPose
from doanet.services.command import Command
from doanet.services.pose_agent.board import DEFAULT_BOARD_POSE, Board, parse_board_pose, parse_board_size
from doanet.services.pose_agent.extrinsics import parse_extrinsics
from doanet.services.pose_agent.factory import make_source
from doanet.services.pose_agent.slam import SlamStreamSource
from doanet.services.pose_agent.sources import PoseSource
from doanet.services.runtime import Envelope, Inbox, Presence, serve, setup_logging

log = logging.getLogger("doanet.pose_agent")
SOURCES = ("static", "scene", "checkerboard", "slam", "tum")

__all__ = ["PoseAgent", "PoseAgentConfig", "main", "make_source", "run"]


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

    def _check_board(self) -> None:
        Board(*parse_board_size(self.board), self.square_m)

    def _check_board_pose(self) -> None:
        parse_board_pose(self.board_pose)

    def _check_extrinsics(self) -> None:
        parse_extrinsics(self.sensor_ids, self.extrinsic, self.extrinsics)


class PoseAgent:
    """Turns a pose source into numbered ``SensorPose`` messages (no zenoh in here)."""

    def __init__(self, source: PoseSource, counters: Counters) -> None:
        self._source = source
        self._counters = counters
        self._seq = 0

    def tick(self, t_ns: int) -> list[SensorPose]:
        out = []
        for m in self._source.poses(t_ns):
            self._seq += 1
            out.append(SensorPose(
                sensor_id=m.sensor_id, seq=self._seq, t_ns=t_ns if m.t_ns is None else m.t_ns,
                position_m=m.pose.position_m, orientation_xyzw=m.pose.orientation_xyzw,
                position_sigma_m=m.position_sigma_m, yaw_sigma_rad=m.yaw_sigma_rad,
                source=self._source.kind,  # type: ignore[arg-type]
            ))
        self._counters.inc("published", len(out))
        if not out:
            self._counters.inc("silent_ticks")
        return out

    def on_slam(self, envelope: Envelope) -> None:
        """Feed one sample of ``doanet/{site}/slam/{robot}`` to a SLAM-stream source."""
        if not isinstance(self._source, SlamStreamSource):
            return
        try:
            msg = decode(envelope.payload, SensorPose)
        except DecodeError as exc:
            self._counters.reject(exc.reason, envelope.key, exc.detail)
            return
        if not self._source.push(msg, envelope.t_recv_ns):
            self._counters.reject("slam_out_of_order", envelope.key, "pose not newer than the last one")


def run(session: zenoh.Session, cfg: PoseAgentConfig, stop: threading.Event,
        source: PoseSource | None = None, counters: Counters | None = None) -> None:
    """Publish until ``stop``; ``source`` (default: built from ``cfg``) is closed at the end."""
    counters = counters or Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "pose-agent", inbox)
    source = source or make_source(cfg, counters)
    agent = PoseAgent(source, counters)
    if cfg.source == "slam":
        inbox.subscribe(session, keys.slam(cfg.site, cfg.slam_robot or cfg.robot_id), "slam")
    publishers: dict[str, zenoh.Publisher] = {}
    period_ns = int(1e9 / cfg.rate_hz)
    next_ns = time.time_ns()
    try:
        while not stop.is_set():
            now = time.time_ns()
            if now >= next_ns:
                for msg in agent.tick(now):
                    if msg.sensor_id not in publishers:
                        publishers[msg.sensor_id] = session.declare_publisher(keys.pose(cfg.site, msg.sensor_id))
                    publishers[msg.sensor_id].put(encode(msg))
                next_ns += period_ns * max(1, (now - next_ns) // period_ns + 1)
            envelope = inbox.get(max(0.0, (next_ns - time.time_ns()) / 1e9))
            if envelope is not None and envelope.query is not None:
                presence.reply(envelope, counters.snapshot)
            elif envelope is not None and envelope.tag == "slam":
                agent.on_slam(envelope)
    finally:
        for pub in publishers.values():
            pub.undeclare()
        presence.close()
        inbox.close()
        close = getattr(source, "close", None)
        if callable(close):
            close()


def main(cfg: PoseAgentConfig) -> int:
    setup_logging(cfg.log_level)
    counters = Counters(log)
    source = make_source(cfg, counters)  # a bad scene, camera or file stops start-up before zenoh is touched
    serve(cfg, lambda session, c, stop: run(session, c, stop, source, counters))
    return 0


COMMAND = Command("pose-agent", "publish the poses of one robot's DOA sensors", PoseAgentConfig, main)
