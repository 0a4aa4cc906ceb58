"""``doanet fusion``: subscribes to a site's DOAs and poses and publishes ``SourceEstimates``."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import cast

import zenoh

from common import keys
from common.codec import DecodeError, decode, encode
from common.config import ServiceConfig, require, setting
from common.counters import Counters
from common.localization import METHODS, Method
from common.messages import DoaFrame, SensorPose
from common.zenoh_session import open_session
from services.command import Command
from services.fusion.core import Fusion, FusionSettings
from services.runtime import Envelope, Inbox, Presence, setup_logging, stop_event

log = logging.getLogger("doanet.fusion")


@dataclass(frozen=True)
class FusionConfig(ServiceConfig):
    method: str = setting("ml", f"localization method: {', '.join(METHODS)}")
    window_s: float = setting(0.06, "grouping window: sound travel across the site plus capture jitter")
    latency_s: float = setting(0.15, "how long to wait for late DOAs beyond the window")
    pose_tolerance_s: float = setting(0.2, "max distance in time from a DOA to its sensor's nearest pose")
    min_sensors: int = setting(2, "sensors needed for an estimate")

    def validate(self) -> None:
        super().validate()
        require(self.method in METHODS, "method", f"must be one of {METHODS}")
        require(0 < self.window_s <= 5, "window_s", "must be in (0, 5]")
        require(0 <= self.latency_s <= 10, "latency_s", "must be in [0, 10]")
        require(0 < self.pose_tolerance_s <= 60, "pose_tolerance_s", "must be in (0, 60]")
        require(self.min_sensors >= 2, "min_sensors", "must be >= 2")

    def settings(self) -> FusionSettings:
        return FusionSettings(self.site, cast(Method, self.method), int(self.window_s * 1e9), int(self.latency_s * 1e9),
                              int(self.pose_tolerance_s * 1e9), self.min_sensors)


def handle(fusion: Fusion, envelope: Envelope) -> None:
    """Decode one sample into the fusion; malformed input is counted, logged once and dropped."""
    fusion.counters.inc("received")
    try:
        if envelope.tag == "doa":
            frame = decode(envelope.payload, DoaFrame)
            if frame.sensor_id != keys.last_chunk(envelope.key):
                raise DecodeError("key_mismatch", f"sensor_id {frame.sensor_id!r} on key {envelope.key}")
            fusion.on_doa(frame)
        else:
            pose = decode(envelope.payload, SensorPose)
            if pose.sensor_id != keys.last_chunk(envelope.key):
                raise DecodeError("key_mismatch", f"sensor_id {pose.sensor_id!r} on key {envelope.key}")
            fusion.on_pose(pose)
    except DecodeError as exc:
        fusion.counters.reject(exc.reason, envelope.key, exc.detail)


def run(session: zenoh.Session, cfg: FusionConfig, stop: threading.Event) -> None:
    counters = Counters(log)
    fusion = Fusion(cfg.settings(), counters)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "fusion", inbox)
    publisher = session.declare_publisher(keys.sources(cfg.site), congestion_control=zenoh.CongestionControl.BLOCK)
    inbox.subscribe(session, keys.doa(cfg.site), "doa")
    inbox.subscribe(session, keys.pose(cfg.site), "pose")
    log.info("fusing %s and %s with %s", keys.doa(cfg.site), keys.pose(cfg.site), cfg.method)
    try:
        while not stop.is_set():
            envelope = inbox.get(0.01)
            if envelope is not None:
                if envelope.query is not None:
                    presence.reply(envelope, counters.snapshot)
                else:
                    handle(fusion, envelope)
            for estimates in fusion.poll(time.time_ns()):
                publisher.put(encode(estimates))
    finally:
        publisher.undeclare()
        presence.close()
        inbox.close()


def main(cfg: FusionConfig) -> int:
    setup_logging(cfg.log_level)
    stop = stop_event()
    with open_session(cfg) as session:
        run(session, cfg, stop)
    return 0


COMMAND = Command("fusion", "fuse a site's DOAs and poses into source estimates", FusionConfig, main)
