"""``doanet view``: a live top-down picture of a site, written to a PNG as estimates arrive.

It subscribes to the site's poses, DOAs and estimates, like any other client,
and redraws ``--out`` (atomically) at most ``--fps`` times a second: open the
file in an image viewer that reloads, or serve it. ``--scene`` adds the truth.
The picture has axes in metres, a 1 m scale bar and a legend (``map_render``). For a 3-D,
zoomable view of the same data use ``doanet foxglove``.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time

import cv2
import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode
from doanet.common.counters import Counters
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimates
from doanet.common.scene import Scene, load_scene
from doanet.services.clients.config import ViewConfig
from doanet.services.clients.map_render import MapCanvas, SiteState, render
from doanet.services.runtime import Envelope, Inbox, Presence, serve

log = logging.getLogger("doanet.view")


def absorb(state: SiteState, envelope: Envelope, counters: Counters) -> bool:
    """Decode one sample into the state; True if it was an estimate (a reason to redraw)."""
    try:
        if envelope.tag == "doa":
            frame = decode(envelope.payload, DoaFrame)
            state.doas[frame.sensor_id] = frame
        elif envelope.tag == "pose":
            pose = decode(envelope.payload, SensorPose)
            state.poses[pose.sensor_id] = pose
        else:
            state.add_estimates(decode(envelope.payload, SourceEstimates))
            return True
    except DecodeError as exc:
        counters.reject(exc.reason, envelope.key, exc.detail)
    return False


def write_png(path: str, image: object) -> None:
    tmp = f"{path}.tmp.png"
    cv2.imwrite(tmp, image)  # type: ignore[call-overload]
    os.replace(tmp, path)


def run(session: zenoh.Session, cfg: ViewConfig, stop: threading.Event) -> int:
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "view", inbox)
    for tag, key in (("doa", keys.doa(cfg.site)), ("pose", keys.pose(cfg.site)), ("sources", keys.sources(cfg.site))):
        inbox.subscribe(session, key, tag)
    scene: Scene | None = load_scene(cfg.scene, cfg.scene_epoch_ns) if cfg.scene else None
    canvas = MapCanvas(scene.room_m[:2] if scene else (cfg.room_m[0], cfg.room_m[1]))
    state, frames, last_draw = SiteState(), 0, 0.0
    deadline = time.monotonic() + cfg.duration_s if cfg.duration_s else math.inf
    try:
        while not stop.is_set() and time.monotonic() < deadline:
            envelope = inbox.get(0.1)
            if envelope is not None and envelope.query is not None:
                presence.reply(envelope, counters.snapshot)
            elif envelope is not None and absorb(state, envelope, counters) \
                    and time.monotonic() - last_draw >= 1.0 / cfg.fps:
                truths = [p for _, p in scene.active_sources(state.estimates.t_ns)] if scene and state.estimates \
                    else None
                write_png(cfg.out, render(state, canvas, truths))
                frames, last_draw = frames + 1, time.monotonic()
    finally:
        presence.close()
        inbox.close()
    log.info("wrote %d pictures to %s", frames, cfg.out)
    return frames


def main(cfg: ViewConfig) -> int:
    serve(cfg, run)
    return 0

