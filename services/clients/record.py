"""``doanet record FILE``: writes a site's DOA and pose streams (and its estimates) to an MCAP file.

MCAP is the robotics log format Foxglove Studio and the ROS 2 tools read. Every zenoh key is one MCAP
channel (topic = the key expression); each message is the sample's payload exactly as it arrived
(``msgpack`` encoding), stamped with the time the recorder received it (``log_time``, UNIX ns). Nothing
is decoded, so ``doanet replay`` puts back the very bytes the fusion saw.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from typing import IO

import zenoh
from mcap.writer import CompressionType, Writer

from doanet.common import keys
from doanet.common.counters import Counters
from doanet.services.clients.config import RecordConfig
from doanet.services.runtime import Inbox, Presence, serve

log = logging.getLogger("doanet.record")
MESSAGE_ENCODING = "msgpack"
SCHEMAS = {"doa": "doanet.DoaFrame", "pose": "doanet.SensorPose", "sources": "doanet.SourceEstimates"}


def stream_of(key: str) -> str:
    """``doa``, ``pose`` or ``sources``: the stream a doanet key belongs to (its third chunk)."""
    parts = key.split("/")
    return parts[2] if len(parts) > 2 else ""


class Recorder:
    """Writes samples to an MCAP stream, one channel per key; no zenoh in here."""

    def __init__(self, stream: IO[bytes]) -> None:
        self._writer = Writer(stream, compression=CompressionType.NONE)
        self._writer.start(profile="", library="doanet")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.count = 0

    def write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        channel = self._channels.get(key)
        if channel is None:
            channel = self._writer.register_channel(key, MESSAGE_ENCODING, self._schema(stream_of(key)))
            self._channels[key] = channel
        seq = self._seq.get(key, 0) + 1
        self._seq[key] = seq
        self._writer.add_message(channel, log_time=log_time_ns, data=payload, publish_time=log_time_ns, sequence=seq)
        self.count += 1

    def close(self) -> None:
        self._writer.finish()

    def _schema(self, stream: str) -> int:
        name = SCHEMAS.get(stream, "doanet.Unknown")
        if name not in self._schemas:
            body = json.dumps({"title": name, "type": "object", "description": "doanet message (DESIGN.md)"})
            self._schemas[name] = self._writer.register_schema(name, "jsonschema", body.encode())
        return self._schemas[name]


def run(session: zenoh.Session, cfg: RecordConfig, stop: threading.Event, ready: threading.Event | None = None) -> int:
    """Record until ``stop`` (or ``duration_s``); returns the number of messages written."""
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "record", inbox)
    inbox.subscribe(session, keys.doa(cfg.site), "doa")
    inbox.subscribe(session, keys.pose(cfg.site), "pose")
    if cfg.sources:
        inbox.subscribe(session, keys.sources(cfg.site), "sources")
    deadline = time.monotonic() + cfg.duration_s if cfg.duration_s else math.inf
    with open(cfg.file, "wb") as fh:
        recorder = Recorder(fh)
        if ready is not None:
            ready.set()
        try:
            while not stop.is_set() and time.monotonic() < deadline:
                envelope = inbox.get(0.05)
                if envelope is None:
                    continue
                if envelope.query is not None:
                    presence.reply(envelope, lambda: {**counters.snapshot(), "written": recorder.count})
                    continue
                recorder.write(envelope.key, envelope.payload, envelope.t_recv_ns)
        finally:
            presence.close()
            inbox.close()
            while (envelope := inbox.get(0.0)) is not None:  # what arrived before the subscribers closed
                if envelope.query is None:
                    recorder.write(envelope.key, envelope.payload, envelope.t_recv_ns)
            recorder.close()
    log.info("wrote %d messages to %s", recorder.count, cfg.file)
    return recorder.count


def main(cfg: RecordConfig) -> int:
    serve(cfg, run)
    return 0

