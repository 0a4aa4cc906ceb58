"""``doanet record FILE``: writes a site's DOA and pose streams (and its estimates) to an MCAP file
that Foxglove decodes and draws.

The file holds the channels ``doanet foxglove`` serves live (foxglove-sdk writes it): every doanet key is a
``json`` channel (topic = the key expression, schema = the message's full JSON Schema), plus the 3-D scene
(``/doanet/scene``, ``foxglove.SceneUpdate``) and the sensor frames (``/tf``, ``foxglove.FrameTransforms``),
both protobuf with the SDK's schemas. Each message is stamped with the time the recorder received it
(``log_time``, UNIX ns). ``doanet replay`` reads the JSON channels back into the same messages, and still
plays files of the older format (raw ``msgpack`` payloads). Payloads that do not decode are counted and
dropped, as in every other service.
"""

from __future__ import annotations

import logging
import threading

import zenoh

from doanet.common.extras import missing_extra
from doanet.common.scene import load_scene
from doanet.services.clients.config import RecordConfig
from doanet.services.runtime import serve

try:
    import foxglove
except ModuleNotFoundError as exc:  # it comes with viz too: a recorder wants the record extra
    raise missing_extra(exc, "record") or exc from None

from doanet.services.clients.foxglove_channels import FoxgloveChannels
from doanet.services.clients.foxglove_live import forward

log = logging.getLogger("doanet.record")


def run(session: zenoh.Session, cfg: RecordConfig, stop: threading.Event, ready: threading.Event | None = None) -> int:
    """Record until ``stop`` (or ``duration_s``); returns the number of doanet messages written."""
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
    serve(cfg, run)
    return 0
