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
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader

from doanet.common import keys
from doanet.common.codec import DecodeError, decode_map, encode
from doanet.common.config import ConfigError
from doanet.services.clients.config import ReplayConfig
from doanet.services.clients.foxglove_schema import KINDS
from doanet.services.runtime import serve

log = logging.getLogger("doanet.replay")
KEYS = {"doa": keys.doa, "pose": keys.pose, "slam": keys.slam}


@dataclass(frozen=True)
class Recorded:
    """One recorded sample: its stream, the last chunk of its key (the sensor id), payload, receive time (ns)."""

    stream: str
    sensor_id: str
    payload: bytes
    log_time_ns: int


def stream_of(key: str) -> str:
    """``doa``, ``pose``, ``slam`` or ``sources``: the stream a doanet key belongs to (its third chunk)."""
    parts = key.split("/")
    return parts[2] if len(parts) > 2 else ""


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


def load(path: str | Path, streams: tuple[str, ...] = ("doa", "pose")) -> list[Recorded]:
    """Every sample of ``streams``; a ``ConfigError`` naming the file when it is not a whole MCAP recording."""
    try:
        return list(read(path, streams))
    except EndOfFile:
        raise ConfigError(f"config key 'file': {str(path)!r} ends early (truncated?): an MCAP recording "
                          "must end with its footer; record it again with doanet record") from None
    except McapError as exc:
        raise ConfigError(f"config key 'file': {str(path)!r} is not an MCAP recording ({exc}); give a file "
                          "written by doanet record") from None


def run(session: zenoh.Session, cfg: ReplayConfig, stop: threading.Event,
        samples: list[Recorded] | None = None) -> int:
    """Publish the recording (``samples``, default: read from ``cfg.file``) onto ``cfg.site``; returns the count."""
    publishers: dict[str, zenoh.Publisher] = {}
    sent = 0
    try:
        samples = load(cfg.file, cfg.streams) if samples is None else samples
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
    samples = load(cfg.file, cfg.streams)  # a bad file stops here, before zenoh is touched
    return 0 if serve(cfg, lambda session, c, stop: run(session, c, stop, samples)) else 1

