"""``doanet pose-agent``: publishes the ``SensorPose`` of each DOA sensor of one robot."""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

import zenoh

from common import keys
from common.codec import encode
from common.config import ServiceConfig, require, setting
from common.counters import Counters
from common.messages import SensorPose
from common.scene import load_scene
from common.zenoh_session import open_session
from services.command import Command
from services.pose_agent.sources import PoseSource, SceneSource, StaticSource, static_pose
from services.runtime import Inbox, Presence, setup_logging, stop_event

log = logging.getLogger("doanet.pose_agent")


@dataclass(frozen=True)
class PoseAgentConfig(ServiceConfig):
    robot_id: str = setting("robot", "robot whose sensors this agent publishes poses for")
    source: str = setting("scene", "pose source: static or scene")
    rate_hz: float = setting(20.0, "poses published per second per sensor")
    scene: str = setting("", "scene file (source=scene)")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    position_noise_m: float = setting(0.0, "source=scene: Gaussian position noise sigma")
    yaw_noise_deg: float = setting(0.0, "source=scene: Gaussian yaw noise sigma")
    sensor_ids: tuple[str, ...] = setting((), "source=static: sensors mounted at the robot pose")
    position_m: tuple[float, ...] = setting((0.0, 0.0, 0.0), "source=static: robot position x,y,z")
    yaw_deg: float = setting(0.0, "source=static: robot heading")
    seed: int = setting(-1, "noise seed (-1: random)")

    def validate(self) -> None:
        super().validate()
        require(self.source in ("static", "scene"), "source", "must be static or scene")
        require(0 < self.rate_hz <= 1000, "rate_hz", "must be in (0, 1000]")
        require(self.source != "scene" or bool(self.scene), "scene", "source=scene needs a scene file")
        require(self.source != "static" or bool(self.sensor_ids), "sensor_ids", "source=static needs sensors")
        require(len(self.position_m) in (2, 3), "position_m", "must be x,y or x,y,z")
        require(self.position_noise_m >= 0 and self.yaw_noise_deg >= 0, "position_noise_m", "must be >= 0")


def make_source(cfg: PoseAgentConfig) -> PoseSource:
    if cfg.source == "static":
        return StaticSource(cfg.sensor_ids, static_pose(cfg.position_m, cfg.yaw_deg))
    scene = load_scene(cfg.scene, cfg.scene_epoch_ns)
    return SceneSource(scene, cfg.robot_id, cfg.position_noise_m, math.radians(cfg.yaw_noise_deg),
                       None if cfg.seed < 0 else cfg.seed)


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
                sensor_id=m.sensor_id, seq=self._seq, t_ns=t_ns, position_m=m.pose.position_m,
                orientation_xyzw=m.pose.orientation_xyzw, position_sigma_m=m.position_sigma_m,
                yaw_sigma_rad=m.yaw_sigma_rad, source=self._source.kind,  # type: ignore[arg-type]
            ))
        self._counters.inc("published", len(out))
        return out


def run(session: zenoh.Session, cfg: PoseAgentConfig, stop: threading.Event) -> None:
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "pose-agent", inbox)
    agent = PoseAgent(make_source(cfg), counters)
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
    finally:
        for pub in publishers.values():
            pub.undeclare()
        presence.close()
        inbox.close()


def main(cfg: PoseAgentConfig) -> int:
    setup_logging(cfg.log_level)
    make_source(cfg)  # a bad scene or robot id stops start-up before zenoh is touched
    stop = stop_event()
    with open_session(cfg) as session:
        run(session, cfg, stop)
    return 0


COMMAND = Command("pose-agent", "publish the poses of one robot's DOA sensors", PoseAgentConfig, main)
