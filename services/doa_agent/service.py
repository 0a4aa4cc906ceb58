"""``doanet doa-agent``: publishes one ``DoaFrame`` per analysed block of one sensor."""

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
from common.messages import DoaFrame
from common.scene import load_scene
from common.zenoh_session import open_session
from services.command import Command
from services.doa_agent.bearings import BearingSimulator
from services.runtime import Inbox, Presence, setup_logging, stop_event

log = logging.getLogger("doanet.doa_agent")


@dataclass(frozen=True)
class DoaAgentConfig(ServiceConfig):
    sensor_id: str = setting("sensor", "id of the microphone array this agent runs")
    source: str = setting("bearings", "DOA source: bearings (geometric simulation)")
    rate_hz: float = setting(10.0, "analysed blocks per second")
    sigma_deg: float = setting(0.0, "bearing sigma published with every frame (0: the scene's)")
    scene: str = setting("", "scene file (source=bearings)")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    elevation: bool = setting(False, "source=bearings: also report elevation")
    detection_prob: float = setting(1.0, "source=bearings: probability that a sounding source is heard")
    seed: int = setting(-1, "noise seed (-1: random)")

    def validate(self) -> None:
        super().validate()
        require(keys.is_valid_id(self.sensor_id), "sensor_id", "not a valid id")
        require(self.source == "bearings", "source", "must be bearings")
        require(0 < self.rate_hz <= 1000, "rate_hz", "must be in (0, 1000]")
        require(0 <= self.sigma_deg <= 180, "sigma_deg", "must be in [0, 180]")
        require(bool(self.scene), "scene", "source=bearings needs a scene file")
        require(0 <= self.detection_prob <= 1, "detection_prob", "must be in [0, 1]")


def make_simulator(cfg: DoaAgentConfig) -> BearingSimulator:
    scene = load_scene(cfg.scene, cfg.scene_epoch_ns)
    _, spec = scene.sensor(cfg.sensor_id)
    sigma = math.radians(cfg.sigma_deg) if cfg.sigma_deg > 0 else spec.sigma_rad
    return BearingSimulator(scene, cfg.sensor_id, sigma, cfg.elevation, cfg.detection_prob,
                            None if cfg.seed < 0 else cfg.seed)


class DoaAgent:
    """Numbers the blocks of a DOA source into ``DoaFrame`` messages (no zenoh in here)."""

    def __init__(self, sensor_id: str, simulator: BearingSimulator, counters: Counters) -> None:
        self._sensor_id = sensor_id
        self._sim = simulator
        self._counters = counters
        self._seq = 0

    def block(self, t_ns: int) -> DoaFrame:
        self._seq += 1
        detections = self._sim.detect(t_ns)
        self._counters.inc("frames")
        self._counters.inc("detections", len(detections))
        return DoaFrame(self._sensor_id, self._seq, t_ns, detections, self._sim.sigma_rad,
                        self._sim.ambiguity)


def run(session: zenoh.Session, cfg: DoaAgentConfig, stop: threading.Event) -> None:
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "doa-agent", inbox)
    agent = DoaAgent(cfg.sensor_id, make_simulator(cfg), counters)
    publisher = session.declare_publisher(keys.doa(cfg.site, cfg.sensor_id),
                                          congestion_control=zenoh.CongestionControl.BLOCK)
    period_ns = int(1e9 / cfg.rate_hz)
    next_ns = (time.time_ns() // period_ns + 1) * period_ns  # blocks on the shared rate grid
    try:
        while not stop.is_set():
            now = time.time_ns()
            if now >= next_ns:
                block_t = (now // period_ns) * period_ns
                publisher.put(encode(agent.block(block_t)))
                next_ns = block_t + period_ns
            envelope = inbox.get(max(0.0, (next_ns - time.time_ns()) / 1e9))
            if envelope is not None and envelope.query is not None:
                presence.reply(envelope, counters.snapshot)
    finally:
        publisher.undeclare()
        presence.close()
        inbox.close()


def main(cfg: DoaAgentConfig) -> int:
    setup_logging(cfg.log_level)
    make_simulator(cfg)  # a bad scene or sensor id stops start-up before zenoh is touched
    stop = stop_event()
    with open_session(cfg) as session:
        run(session, cfg, stop)
    return 0


COMMAND = Command("doa-agent", "publish the DOAs one microphone array hears", DoaAgentConfig, main)
