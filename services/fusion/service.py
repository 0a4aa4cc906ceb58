"""``doanet fusion``: subscribes to a site's DOAs and poses and publishes ``SourceEstimates``."""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode, encode
from doanet.common.config import ServiceConfig, require, setting
from doanet.common.counters import Counters
from doanet.common.localization import METHODS, Method
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimates
from doanet.services.command import Command
from doanet.services.fusion.core import Emission, Fusion, FusionSettings
from doanet.services.fusion.metrics import Percentiles
from doanet.services.fusion.replica import Replica
from doanet.services.fusion.seq_watch import SeqWatch
from doanet.services.fusion.track_ids import TrackIds
from doanet.services.fusion.tracking import TrackerSettings
from doanet.services.runtime import Envelope, Inbox, Presence, serve

log = logging.getLogger("doanet.fusion")
S = 1_000_000_000


@dataclass(frozen=True)
class FusionConfig(ServiceConfig):
    method: str = setting("ml", f"localization method: {', '.join(METHODS)}")
    dims: int = setting(2, "2 (x, y) or 3 (x, y, z; needs DOA elevations)")
    window_s: float = setting(0.06, "grouping window: sound travel across the site plus capture jitter")
    latency_s: float = setting(0.15, "how long (message time) to wait for late DOAs beyond the window")
    timeout_s: float = setting(0.3, "idle wall time beyond window+latency after which a group closes anyway")
    pose_tolerance_s: float = setting(0.2, "max distance in time from a DOA to its sensor's nearest pose")
    sensor_timeout_s: float = setting(2.0, "a sensor silent this long (message time) is not waited for")
    future_s: float = setting(2.0, "DOAs stamped further than this ahead of the fusion's clock are rejected")
    min_sensors: int = setting(2, "sensors needed for an estimate")
    gate_sigma: float = setting(3.0, "association gate on the normalised bearing residual")
    max_sources: int = setting(8, "most sources located per group")
    range_m: float = setting(10.0, "grid methods: side of the search grid around the WLS solution (range)")
    precision_m: float = setting(0.0, "grid methods: grid spacing (precision_grid); 0: the method's default")
    max_subset_size: int = setting(0, "rwls: largest subset; 0: all sizes")
    track: bool = setting(True, "track sources (Kalman) and publish filtered tracks; false: raw estimates")
    confirm_hits: int = setting(3, "updates before a track is confirmed and published")
    delete_after_s: float = setting(2.0, "a confirmed track not updated this long is deleted")
    birth_min_sensors: int = setting(3, "sensors an estimate needs to start a track (fewer if fewer are live)")
    accel_sigma_m_s2: float = setting(0.2, "tracker process noise: source acceleration sigma")
    measurement_floor_m: float = setting(0.1, "added in quadrature to every estimate's CRB sigma")
    birth_exclusion_m: float = setting(0.5, "no new track this close to a confirmed one (its outliers)")
    batch: int = setting(2000, "most inputs handled between two looks at the groups")
    replica: bool = setting(False, "one of several fusion replicas of the site: only the senior live one "
                                   "publishes, the others follow the same input (needs a distinct --service-id)")

    def validate(self) -> None:
        super().validate()
        require(self.method in METHODS, "method", f"must be one of {METHODS}")
        require(self.dims in (2, 3), "dims", "must be 2 or 3")
        require(0 < self.window_s <= 5, "window_s", "must be in (0, 5]")
        require(0 <= self.latency_s <= 10, "latency_s", "must be in [0, 10]")
        require(0 <= self.timeout_s <= 60, "timeout_s", "must be in [0, 60]")
        require(0 < self.pose_tolerance_s <= 60, "pose_tolerance_s", "must be in (0, 60]")
        require(self.sensor_timeout_s > 0 and self.future_s > 0, "sensor_timeout_s/future_s", "must be > 0")
        require(self.min_sensors >= 2, "min_sensors", "must be >= 2")
        require(self.gate_sigma > 0 and self.max_sources >= 1, "gate_sigma/max_sources", "must be > 0 and >= 1")
        require(self.range_m > 0 and self.precision_m >= 0, "range_m/precision_m", "must be > 0 and >= 0")
        require(self.max_subset_size >= 0, "max_subset_size", "must be >= 0")
        require(self.confirm_hits >= 1 and self.delete_after_s > 0, "confirm_hits/delete_after_s", "must be >= 1, > 0")
        require(self.birth_min_sensors >= 2, "birth_min_sensors", "must be >= 2")
        require(min(self.accel_sigma_m_s2, self.measurement_floor_m, self.birth_exclusion_m) >= 0,
                "accel_sigma_m_s2/measurement_floor_m/birth_exclusion_m", "must be >= 0")
        require(self.batch >= 1, "batch", "must be >= 1")
        require(not self.replica or bool(self.service_id), "service_id", "each replica needs its own id")

    def settings(self) -> FusionSettings:
        tracker = TrackerSettings(self.dims, self.accel_sigma_m_s2, measurement_floor_m=self.measurement_floor_m,
                                  birth_exclusion_m=self.birth_exclusion_m, birth_min_sensors=self.birth_min_sensors,
                                  confirm_hits=self.confirm_hits,
                                  delete_after_ns=int(self.delete_after_s * S))
        options: dict[str, Any] = {"range_m": self.range_m}
        if self.precision_m:
            options["precision_m"] = self.precision_m
        if self.max_subset_size:
            options["max_subset_size"] = self.max_subset_size
        return FusionSettings(
            self.site, cast(Method, self.method), int(self.window_s * S), int(self.latency_s * S),
            int(self.pose_tolerance_s * S), self.min_sensors, self.dims, int(self.timeout_s * S),
            int(self.sensor_timeout_s * S), self.gate_sigma, self.max_sources, self.track, tracker, options)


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

    def status(self) -> dict[str, object]:
        return {**self.fusion.counters.snapshot(), "latency_ms": self.latency_ms.summary(),
                "age_ms": self.age_ms.summary(), "live_sensors": len(self.fusion.grouper.live_sensors()),
                "pending": len(self.fusion.grouper), "tracks": len(self.fusion.tracker.tracks),
                "seq": self.seqs.per_sensor(),
                **({"replica": self.replica.state.status()} if self.replica is not None else {})}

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
    try:
        while not stop.is_set():
            loop.once(0.01)
            if replica is not None:
                replica.poll()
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


COMMAND = Command("fusion", "fuse a site's DOAs and poses into source estimates", FusionConfig, main)
