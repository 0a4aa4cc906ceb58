"""``doanet record FILE``: writes a site's DOA and pose streams (and its estimates) to an MCAP file
that Foxglove decodes and draws.

The file holds the channels ``doanet foxglove`` serves live (foxglove-sdk writes it): every doanet key is a
``json`` channel (topic = the key expression, schema = the message's full JSON Schema), plus the 3-D scene
(``/doanet/scene``, ``foxglove.SceneUpdate``) and the sensor frames (``/tf``, ``foxglove.FrameTransforms``),
both protobuf with the SDK's schemas. Each message is stamped with the time the recorder received it
(``log_time``, UNIX ns). ``doanet replay`` reads the JSON channels back into the same messages, and still
plays files of the older format (raw ``msgpack`` payloads, written before doanet 0.2). Payloads that do not
decode are counted and dropped, as in every other service.
"""

from __future__ import annotations

import logging
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import zenoh

from doanet.common.config import ServiceConfig, require, setting
from doanet.common.scene import load_scene
from doanet.services.clients.foxglove_schema import viz_missing
from doanet.services.command import Command
from doanet.services.runtime import serve

log = logging.getLogger("doanet.record")


@dataclass(frozen=True)
class RecordConfig(ServiceConfig):
    file: str = setting("", "MCAP file to write", positional=True)
    duration_s: float = setting(0.0, "stop after this many seconds (0: until Ctrl-C)")
    sources: bool = setting(True, "also record the fusion's estimates (doanet/{site}/sources)")
    scene: str = setting("", "scene file: also record the true sources and robots in the 3-D scene")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")

    def validate(self) -> None:
        super().validate()
        require(bool(self.file), "file", "give the MCAP file to write")
        require(Path(self.file).parent.is_dir(), "file", f"folder of {self.file!r} does not exist")
        require(self.duration_s >= 0, "duration_s", "must be >= 0")


def stream_of(key: str) -> str:
    """``doa``, ``pose`` or ``sources``: the stream a doanet key belongs to (its third chunk)."""
    parts = key.split("/")
    return parts[2] if len(parts) > 2 else ""


def run(session: zenoh.Session, cfg: RecordConfig, stop: threading.Event, ready: threading.Event | None = None) -> int:
    """Record until ``stop`` (or ``duration_s``); returns the number of doanet messages written."""
    import foxglove

    from doanet.services.clients.foxglove_channels import FoxgloveChannels
    from doanet.services.clients.foxglove_live import forward

    scene = load_scene(cfg.scene, cfg.scene_epoch_ns) if cfg.scene else None
    context = foxglove.Context()
    writer = foxglove.open_mcap(cfg.file, allow_overwrite=True, context=context)
    channels = FoxgloveChannels(context, scene)
    if ready is not None:
        ready.set()
    try:
        count = forward(session, cfg, stop, channels, "record", cfg.duration_s, cfg.sources)
    finally:
        channels.close()
        writer.close()
    log.info("wrote %d messages to %s", count, cfg.file)
    return count


def main(cfg: RecordConfig) -> int:
    if missing := viz_missing():
        print(f"doanet record {missing}", file=sys.stderr)
        return 4
    serve(cfg, run)
    return 0


COMMAND = Command("record", "record a site's DOA and pose streams to an MCAP file", RecordConfig, main)
