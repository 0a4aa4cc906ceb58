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

import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode, encode
from doanet.common.counters import Counters
from doanet.common.messages import SensorPose
from doanet.services.pose_agent.config import PoseAgentConfig
from doanet.services.pose_agent.factory import make_source
from doanet.services.pose_agent.slam import SlamStreamSource
from doanet.services.pose_agent.sources import PoseSource
from doanet.services.runtime import Envelope, Inbox, Presence, serve, setup_logging

log = logging.getLogger("doanet.pose_agent")

__all__ = ["PoseAgent", "PoseAgentConfig", "main", "make_source", "run"]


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

