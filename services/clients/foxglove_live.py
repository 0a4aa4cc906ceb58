"""``doanet foxglove``: a live Foxglove WebSocket server showing a site in 3-D.

Subscribes to the site's poses, DOAs and estimates like any client and serves them with foxglove-sdk
(protocol ``foxglove.websocket.v1``) on ``ws://HOST:PORT`` (127.0.0.1:8765 by default): a
``foxglove.SceneUpdate`` channel ``/doanet/scene`` (arrays and their heading, bearing rays, estimates with
2-sigma ellipsoids and trails, the truth with ``--scene``), ``foxglove.FrameTransforms`` on ``/tf`` and
every doanet message as JSON on its own key. Open Foxglove, "Open connection", Foxglove WebSocket, the URL
printed at start-up; import ``deploy/foxglove/doanet.json`` as the layout.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

import foxglove  # the viz extra (common.extras names it when missing)
import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode
from doanet.common.config import ServiceConfig
from doanet.common.counters import Counters
from doanet.common.scene import Scene, load_scene
from doanet.services.clients.config import FoxgloveConfig
from doanet.services.clients.foxglove_channels import FoxgloveChannels
from doanet.services.clients.foxglove_schema import KINDS
from doanet.services.runtime import Inbox, Presence, serve

log = logging.getLogger("doanet.foxglove")


def forward(session: zenoh.Session, cfg: ServiceConfig, stop: threading.Event, channels: FoxgloveChannels,
            role: str, duration_s: float, sources: bool = True) -> int:
    """Feed the site's streams into ``channels`` until ``stop`` or ``duration_s``; returns messages logged.

    Shared by ``doanet foxglove`` (live server) and ``doanet record`` (MCAP file). Payloads that do not decode
    are counted and dropped; status queries are answered from this loop.
    """
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, role, inbox)
    inbox.subscribe(session, keys.doa(cfg.site), "doa")
    inbox.subscribe(session, keys.pose(cfg.site), "pose")
    inbox.subscribe(session, keys.slam(cfg.site), "slam")  # robots' own poses, when a SLAM system gives them
    if sources:
        inbox.subscribe(session, keys.sources(cfg.site), "sources")
    logged = 0
    deadline = time.monotonic() + duration_s if duration_s else math.inf

    def _take(envelope_wait_s: float) -> bool:
        nonlocal logged
        envelope = inbox.get(envelope_wait_s)
        if envelope is None:
            return False
        if envelope.query is not None:
            presence.reply(envelope, lambda: {**counters.snapshot(), "logged": logged})
            return True
        try:
            message = decode(envelope.payload, KINDS[envelope.tag])
            channels.log(envelope.key, envelope.tag, message, envelope.t_recv_ns)
            logged += 1
        except DecodeError as exc:
            counters.reject(exc.reason, envelope.key, exc.detail)
        return True

    try:
        while not stop.is_set() and time.monotonic() < deadline:
            _take(0.05)
    finally:
        presence.close()
        inbox.close()
        while _take(0.0):  # what arrived before the subscribers closed
            pass
    return logged


def run(session: zenoh.Session, cfg: FoxgloveConfig, stop: threading.Event,
        on_start: Callable[[int], None] | None = None) -> int:
    """Serve the site until ``stop``; ``on_start`` gets the bound port. Returns the messages logged."""
    scene: Scene | None = load_scene(cfg.scene, cfg.scene_epoch_ns) if cfg.scene else None
    context = foxglove.Context()
    server = foxglove.start_server(name=f"doanet {cfg.site}", host=cfg.host, port=cfg.port, context=context)
    channels = FoxgloveChannels(context, scene)
    log.info("Foxglove WebSocket server on ws://%s:%d (site %s)", cfg.host, server.port, cfg.site)
    print(f"doanet foxglove: open ws://{cfg.host}:{server.port} in Foxglove (Open connection > Foxglove "
          "WebSocket); layout deploy/foxglove/doanet.json", flush=True)
    if on_start is not None:
        on_start(server.port)
    try:
        return forward(session, cfg, stop, channels, "foxglove", cfg.duration_s)
    finally:
        channels.close()
        server.stop()


def main(cfg: FoxgloveConfig) -> int:
    serve(cfg, run)
    return 0
