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
from doanet.common.codec import DecodeError, encode
from doanet.common.counters import Counters, guarded
from doanet.common.messages import DoaFrame, SourceEstimates
from doanet.services.fusion.config import FusionConfig
from doanet.services.fusion.core import Emission, Fusion
from doanet.services.fusion.intake import Intake, decode_input
from doanet.services.fusion.metrics import Collections, Percentiles
from doanet.services.fusion.replica import Replica
from doanet.services.fusion.seq_watch import SeqWatch
from doanet.services.fusion.silence import Silence
from doanet.services.fusion.subscriptions import Subscriptions
from doanet.services.fusion.track_ids import TrackIds
from doanet.services.runtime import Envelope, Inbox, Presence, serve

log = logging.getLogger("doanet.fusion")
S = 1_000_000_000
SILENCE_LOOK_S = 5.0  # how often the fusion checks whether (and why) it publishes nothing
EXPIRE_EVERY_NS = S // 2


def handle(fusion: Fusion, envelope: Envelope) -> None:
    """Decode one sample into the fusion with no time, sensor or clock checks (``Intake`` adds them)."""
    fusion.counters.inc("received")
    try:
        msg = decode_input(envelope)
    except DecodeError as exc:
        fusion.counters.reject(exc.reason, envelope.key, exc.detail)
        return
    if isinstance(msg, DoaFrame):
        fusion.on_doa(msg, envelope.t_recv_ns)
    else:
        fusion.on_pose(msg)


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
    """One pass of the service loop: drain a batch, poll the groups, publish, keep latency statistics.

    Every handler runs ``guarded``: an exception is counted (``errors_{handler}``) and the loop goes on.
    ``stop`` is looked at between inputs, so a stop request waits for one input at most.
    """

    def __init__(self, fusion: Fusion, cfg: FusionConfig, inbox: Inbox, presence: Presence,
                 publish: Any, stop: threading.Event | None = None, intake: Intake | None = None,
                 replica: Replica | None = None) -> None:
        self.fusion, self.cfg, self.inbox, self.presence, self.publish = fusion, cfg, inbox, presence, publish
        self.intake = intake or Intake(fusion, cfg.intake())
        self.stop = stop or threading.Event()
        self._expired_at_ns = 0
        self.replica = replica
        self.seqs = SeqWatch(fusion.counters)
        self.intake.seqs = self.seqs
        # Published ids are unique across restarts (track_ids.py); a replica also hands them over.
        self.gate: Callable[[SourceEstimates], SourceEstimates | None] = (
            replica.gate if replica is not None else TrackIds().relabel)
        self.latency_ms = Percentiles()
        self.age_ms = Percentiles()
        self.collections: Collections | None = None  # the garbage collector's pauses, when ``run`` watches them
        self.silence = Silence(cfg.min_sensors, cfg.dims)

    def status(self) -> dict[str, object]:
        return {**self.fusion.counters.snapshot(), "latency_ms": self.latency_ms.summary(),
                "age_ms": self.age_ms.summary(),
                **({"gc": self.collections.summary()} if self.collections is not None else {}),
                "live_sensors": self.fusion.grouper.live_count(),
                "pending": len(self.fusion.grouper), "tracks": len(self.fusion.tracker.tracks),
                "silent_because": self.silence.reason, "inbox_bytes": self.inbox.queued_bytes,
                **self.intake.status(), "seq": self.seqs.per_sensor(),
                **({"replica": self.replica.state.status()} if self.replica is not None else {})}

    def look_at_silence(self) -> None:
        """Log once why nothing is published, when that is the case (see :mod:`.silence`)."""
        reason = self.silence.update(self.fusion.counters.snapshot(), self.fusion.grouper.live_count())
        if reason is not None:
            log.warning("publishing nothing: %s", reason)

    def once(self, wait_s: float) -> None:
        counters = self.fusion.counters
        drained = 0
        envelope = self.inbox.get(wait_s)
        while envelope is not None:
            if envelope.query is not None:
                guarded(counters, "status", self.presence.reply, envelope, self.status)
            else:
                guarded(counters, envelope.tag, self.intake.handle, envelope)
            drained += 1
            more = drained < self.cfg.batch and not self.stop.is_set()
            envelope = self.inbox.get(0.0) if more else None
        idle = drained < self.cfg.batch
        now = time.time_ns()
        if now - self._expired_at_ns >= EXPIRE_EVERY_NS:
            self._expired_at_ns = now
            guarded(counters, "expire", self.intake.expire, now)
        emissions = guarded(counters, "poll", self.fusion.poll, now if idle else None)
        guarded(counters, "publish", self.emit, emissions or [])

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
    intake = Intake(fusion, cfg.intake())
    subscriptions = Subscriptions(session, cfg.site, inbox, intake)
    presence = Presence(session, cfg, "fusion", inbox)  # alive only once it listens
    replica = Replica(session, cfg.site, cfg.service_id) if cfg.replica else None
    loop = Loop(fusion, cfg, inbox, presence, publisher.put, stop, intake, replica)
    log.info("fusing %s and %s with %s in %dD", keys.doa(cfg.site), keys.pose(cfg.site), cfg.method, cfg.dims)
    next_look = time.monotonic()
    loop.collections = Collections()
    loop.collections.freeze()
    try:
        while not stop.is_set():
            loop.once(0.01)
            if replica is not None:
                replica.poll()
            guarded(counters, "subscriptions", subscriptions.update)
            if time.monotonic() >= next_look:
                next_look = time.monotonic() + SILENCE_LOOK_S
                guarded(counters, "silence", loop.look_at_silence)
            for sensor_id in departures.drain():
                log.info("sensor %s left (liveliness token gone)", sensor_id)
                fusion.sensor_gone(sensor_id)
    finally:
        loop.collections.close()
        if replica is not None:
            replica.close()
        departures.close()
        publisher.undeclare()
        presence.close()
        inbox.close()


def main(cfg: FusionConfig) -> int:
    serve(cfg, run)
    return 0

