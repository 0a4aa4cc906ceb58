"""``doanet fusion``: subscribes to a site's DOAs and poses and publishes ``SourceEstimates``."""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode, encode
from doanet.common.counters import Counters
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimates
from doanet.services.fusion.config import FusionConfig
from doanet.services.fusion.core import Emission, Fusion
from doanet.services.fusion.metrics import Percentiles
from doanet.services.fusion.replica import Replica
from doanet.services.fusion.seq_watch import SeqWatch
from doanet.services.fusion.silence import Silence
from doanet.services.fusion.track_ids import TrackIds
from doanet.services.runtime import Envelope, Inbox, Presence, serve

log = logging.getLogger("doanet.fusion")
S = 1_000_000_000
SILENCE_LOOK_S = 5.0  # how often the fusion checks whether (and why) it publishes nothing


def handle(fusion: Fusion, envelope: Envelope, future_ns: int | None = None, seqs: SeqWatch | None = None) -> None:
    """Decode one sample into the fusion; malformed input is counted, logged once and dropped."""
    fusion.counters.inc("received")
    try:
        if envelope.tag == "doa":
            frame = decode(envelope.payload, DoaFrame)
            _check_key(frame.sensor_id, envelope.key)
            if seqs is not None:  # what arrived, even if refused below; gaps are what never did
                seqs.see(frame.sensor_id, frame.seq)
            if future_ns is not None and frame.t_ns > envelope.t_recv_ns + future_ns:
                raise DecodeError("future_time", f"t_ns is {(frame.t_ns - envelope.t_recv_ns) / 1e9:.3f} s ahead")
            fusion.on_doa(frame, envelope.t_recv_ns)
        else:
            pose = decode(envelope.payload, SensorPose)
            _check_key(pose.sensor_id, envelope.key)
            fusion.on_pose(pose)
    except DecodeError as exc:
        fusion.counters.reject(exc.reason, envelope.key, exc.detail)


def _check_key(sensor_id: str, key: str) -> None:
    if sensor_id != keys.last_chunk(key):
        raise DecodeError("key_mismatch", f"sensor_id {sensor_id!r} on key {key}")


class Departures:
    """DOA sensors whose liveliness token vanished (``doanet/{site}/alive/doa-agent/{sensor_id}``)."""

    def __init__(self, session: zenoh.Session, site: str) -> None:
        self._gone: collections.deque[str] = collections.deque()

        def _on_change(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                self._gone.append(keys.last_chunk(str(sample.key_expr)))

        self._sub = session.liveliness().declare_subscriber(keys.alive(site, "doa-agent"), _on_change)

    def drain(self) -> list[str]:
        out = []
        while self._gone:
            out.append(self._gone.popleft())
        return out

    def close(self) -> None:
        self._sub.undeclare()


class Loop:
    """One pass of the service loop: drain a batch, poll the groups, publish, keep latency statistics."""

    def __init__(self, fusion: Fusion, cfg: FusionConfig, inbox: Inbox, presence: Presence,
                 publish: Any, replica: Replica | None = None) -> None:
        self.fusion, self.cfg, self.inbox, self.presence, self.publish = fusion, cfg, inbox, presence, publish
        self.replica = replica
        self.seqs = SeqWatch(fusion.counters)
        # Published ids are unique across restarts (track_ids.py); a replica also hands them over.
        self.gate: Callable[[SourceEstimates], SourceEstimates | None] = (
            replica.gate if replica is not None else TrackIds().relabel)
        self.latency_ms = Percentiles()
        self.age_ms = Percentiles()
        self.silence = Silence(cfg.min_sensors, cfg.dims)

    def status(self) -> dict[str, object]:
        return {**self.fusion.counters.snapshot(), "latency_ms": self.latency_ms.summary(),
                "age_ms": self.age_ms.summary(), "live_sensors": len(self.fusion.grouper.live_sensors()),
                "pending": len(self.fusion.grouper), "tracks": len(self.fusion.tracker.tracks),
                "silent_because": self.silence.reason, "seq": self.seqs.per_sensor(),
                **({"replica": self.replica.state.status()} if self.replica is not None else {})}

    def look_at_silence(self) -> None:
        """Log once why nothing is published, when that is the case (see :mod:`.silence`)."""
        reason = self.silence.update(self.fusion.counters.snapshot(), len(self.fusion.grouper.live_sensors()))
        if reason is not None:
            log.warning("publishing nothing: %s", reason)

    def once(self, wait_s: float) -> None:
        drained = 0
        envelope = self.inbox.get(wait_s)
        while envelope is not None:
            if envelope.query is not None:
                self.presence.reply(envelope, self.status)
            else:
                handle(self.fusion, envelope, int(self.cfg.future_s * S), self.seqs)
            drained += 1
            envelope = self.inbox.get(0.0) if drained < self.cfg.batch else None
        idle = drained < self.cfg.batch
        self.emit(self.fusion.poll(time.time_ns() if idle else None))

    def emit(self, emissions: list[Emission]) -> None:
        for e in emissions:
            published = self.gate(e.estimates)
            if published is not None:
                self.publish(encode(published))
            now = time.time_ns()
            self.latency_ms.add((now - e.last_arrival_ns) / 1e6)
            self.age_ms.add((now - e.estimates.t_ns) / 1e6)


def run(session: zenoh.Session, cfg: FusionConfig, stop: threading.Event) -> None:
    counters = Counters(log)
    fusion = Fusion(cfg.settings(), counters)
    inbox = Inbox(counters)
    publisher = session.declare_publisher(keys.sources(cfg.site), congestion_control=zenoh.CongestionControl.BLOCK)
    departures = Departures(session, cfg.site)
    inbox.subscribe(session, keys.doa(cfg.site), "doa")
    inbox.subscribe(session, keys.pose(cfg.site), "pose")
    presence = Presence(session, cfg, "fusion", inbox)  # alive only once it listens
    replica = Replica(session, cfg.site, cfg.service_id) if cfg.replica else None
    loop = Loop(fusion, cfg, inbox, presence, publisher.put, replica)
    log.info("fusing %s and %s with %s in %dD", keys.doa(cfg.site), keys.pose(cfg.site), cfg.method, cfg.dims)
    next_look = time.monotonic()
    try:
        while not stop.is_set():
            loop.once(0.01)
            if replica is not None:
                replica.poll()
            if time.monotonic() >= next_look:
                next_look = time.monotonic() + SILENCE_LOOK_S
                loop.look_at_silence()
            for sensor_id in departures.drain():
                log.info("sensor %s left (liveliness token gone)", sensor_id)
                fusion.sensor_gone(sensor_id)
    finally:
        if replica is not None:
            replica.close()
        departures.close()
        publisher.undeclare()
        presence.close()
        inbox.close()


def main(cfg: FusionConfig) -> int:
    serve(cfg, run)
    return 0

