"""``doanet replay FILE``: plays a recording back onto zenoh, at the recorded pace or faster.

It reads both kinds of ``doanet record`` files: the current one (each message a JSON object on a ``json``
channel, beside the Foxglove scene channels, which replay skips) and the older one (raw ``msgpack``
payloads). The messages go out msgpack-encoded, as the producers sent them, in the order they were
recorded; only the site of their keys may change (``--site``). Message time stamps are the recorded
ones, and the fusion groups and tracks by message time, so a fresh fusion fed a replay gives the
estimates the live one gave. That holds while the reordering the network adds (a few ms between
different keys) times ``speed`` stays well inside the fusion's ``latency_s``: recorded pace or a few
times faster reproduces a run exactly; ``speed 0`` (as fast as possible) is for a quick look.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import zenoh
from mcap.reader import make_reader

from doanet.common import keys
from doanet.common.codec import DecodeError, decode_map, encode
from doanet.common.config import ServiceConfig, require, setting
from doanet.services.clients.foxglove_schema import KINDS
from doanet.services.clients.record import stream_of
from doanet.services.command import Command
from doanet.services.runtime import serve

log = logging.getLogger("doanet.replay")
KEYS = {"doa": keys.doa, "pose": keys.pose, "slam": keys.slam}


@dataclass(frozen=True)
class ReplayConfig(ServiceConfig):
    file: str = setting("", "MCAP file written by doanet record", positional=True)
    speed: float = setting(1.0, "playback speed: 1 as recorded, 10 ten times faster, 0 as fast as possible")
    streams: tuple[str, ...] = setting(("doa", "pose"), "which recorded streams to publish: doa, pose, slam")
    wait_s: float = setting(0.5, "pause after declaring publishers, so that routes to subscribers exist")

    def validate(self) -> None:
        super().validate()
        require(Path(self.file).is_file(), "file", f"no such recording {self.file!r}")
        require(self.speed >= 0, "speed", "must be >= 0 (0: as fast as possible)")
        require(set(self.streams) <= set(KEYS), "streams", f"must be among {sorted(KEYS)}")
        require(self.wait_s >= 0, "wait_s", "must be >= 0")


@dataclass(frozen=True)
class Recorded:
    """One recorded sample: its stream, the last chunk of its key (the sensor id), payload, receive time (ns)."""

    stream: str
    sensor_id: str
    payload: bytes
    log_time_ns: int


def read(path: str | Path, streams: tuple[str, ...] = ("doa", "pose")) -> Iterator[Recorded]:
    """The samples of ``streams`` in a recording, in the order they were written (arrival order).

    ``payload`` is the msgpack payload in either file format: as recorded (``msgpack`` channels) or encoded
    from the recorded JSON object (``json`` channels). A JSON message that is not a valid doanet message is
    logged and skipped.
    """
    with open(path, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            stream = stream_of(channel.topic)
            if stream not in streams or channel.message_encoding not in ("msgpack", "json"):
                continue
            payload = bytes(message.data)
            if channel.message_encoding == "json":
                try:
                    payload = encode(decode_map(json.loads(payload), KINDS[stream]))
                except (ValueError, DecodeError) as exc:  # json.JSONDecodeError is a ValueError
                    log.warning("skipped a bad %s message on %s: %s", stream, channel.topic, exc)
                    continue
            yield Recorded(stream, keys.last_chunk(channel.topic), payload, message.log_time)


def pace(samples: Iterator[Recorded], speed: float, stop: threading.Event) -> Iterator[Recorded]:
    """Yield samples when their turn comes: recorded gaps divided by ``speed`` (0: no waiting)."""
    first: int | None = None
    start = time.monotonic()
    for sample in samples:
        if stop.is_set():
            return
        if speed > 0:
            first = sample.log_time_ns if first is None else first
            delay = start + (sample.log_time_ns - first) / 1e9 / speed - time.monotonic()
            if delay > 0 and stop.wait(delay):
                return
        yield sample


def run(session: zenoh.Session, cfg: ReplayConfig, stop: threading.Event) -> int:
    """Publish the recording onto ``cfg.site``; returns the number of samples sent."""
    publishers: dict[str, zenoh.Publisher] = {}
    sent = 0
    try:
        samples = list(read(cfg.file, cfg.streams))
        for sample in samples:
            key = KEYS[sample.stream](cfg.site, sample.sensor_id)
            if key not in publishers:
                publishers[key] = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        if stop.wait(cfg.wait_s):
            return 0
        for sample in pace(iter(samples), cfg.speed, stop):
            publishers[KEYS[sample.stream](cfg.site, sample.sensor_id)].put(sample.payload)
            sent += 1
    finally:
        for pub in publishers.values():
            pub.undeclare()
    log.info("replayed %d samples of %s at speed %g", sent, cfg.file, cfg.speed)
    return sent


def main(cfg: ReplayConfig) -> int:
    return 0 if serve(cfg, run) else 1


COMMAND = Command("replay", "play a recording back onto zenoh at recorded or faster speed", ReplayConfig, main)
