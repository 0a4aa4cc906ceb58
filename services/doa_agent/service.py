"""``doanet doa-agent``: publishes one ``DoaFrame`` per analysed block of one microphone array.

Sources: ``live`` (a sound device by name), ``file`` (a recording), ``sim``
(microphone signals synthesised from the scene's room) — all through the same
MUSIC/SRP-PHAT pipeline of ``common.doa`` — and ``bearings``, the geometric
simulator that load tests run on.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Iterator

import zenoh

from doanet.common import keys
from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.doa.processor import DoaProcessor
from doanet.common.messages import Detection, DoaFrame
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.doa_agent.detectors import (
    Sensor,
    audio_detections,
    check_audio,
    make_audio_source,
    make_bearings,
    sensor_and_array,
)
from doanet.services.runtime import Inbox, Presence, serve

log = logging.getLogger("doanet.doa_agent")
Item = tuple[int, tuple[Detection, ...]] | Exception | None  # a frame's time and detections; an error; the end


class DoaAgent:
    """Numbers one sensor's detections into ``DoaFrame`` messages (no zenoh in here)."""

    def __init__(self, sensor: Sensor, counters: Counters) -> None:
        self.sensor = sensor
        self._counters = counters
        self._seq = 0

    def frame(self, t_ns: int, detections: tuple[Detection, ...]) -> DoaFrame:
        self._seq += 1
        self._counters.inc("frames")
        self._counters.inc("detections", len(detections))
        return DoaFrame(self.sensor.sensor_id, self._seq, t_ns, detections, self.sensor.sigma_rad,
                        self.sensor.ambiguity, self.sensor.mirror_normal)


def timed_bearings(cfg: DoaAgentConfig, stop: threading.Event) -> Iterator[tuple[int, tuple[Detection, ...]]]:
    """The geometric simulator on the shared wall-clock grid of ``rate_hz``."""
    sensor, array, scene = sensor_and_array(cfg)
    assert scene is not None
    sim = make_bearings(cfg, sensor, array, scene)
    period_ns = int(1e9 / cfg.rate_hz)
    next_ns = (time.time_ns() // period_ns + 1) * period_ns
    while not stop.is_set():
        stop.wait(max(0.0, (next_ns - time.time_ns()) / 1e9))
        block_t = (time.time_ns() // period_ns) * period_ns
        yield block_t, sim.detect(block_t)
        next_ns = block_t + period_ns


def detections(cfg: DoaAgentConfig, stop: threading.Event,
               counters: Counters | None = None) -> Iterator[tuple[int, tuple[Detection, ...]]]:
    if cfg.source == "bearings":
        return timed_bearings(cfg, stop)
    _, array, scene = sensor_and_array(cfg)
    source = make_audio_source(cfg, array, scene, counters, stop)
    return audio_detections(DoaProcessor(array, cfg.processing()), source)


#: Frames the pipeline thread may have ready before the publisher takes them.
FRAME_QUEUE = 32
#: On the way out the pipeline thread gets this long to close its source (it is a daemon thread after that).
PIPELINE_EXIT_S = 5.0


def _pump(stream: Iterator[tuple[int, tuple[Detection, ...]]], frames: queue.Queue[Item],
          done: threading.Event) -> None:
    """The pipeline thread: runs the detection stream into ``frames`` and ends it (closing its source)."""
    try:
        for item in stream:
            if done.is_set():
                break
            frames.put(item)
    except Exception as exc:  # reported by the service loop, which then stops
        frames.put(exc)
        return
    finally:
        close = getattr(stream, "close", None)
        if close is not None:
            close()  # ends the audio source (a live stream, a file)
    frames.put(None)


def run(session: zenoh.Session, cfg: DoaAgentConfig, stop: threading.Event) -> None:
    """Publish every frame of the detection stream; status queries are answered meanwhile, also while the
    stream waits (a lost device), because the stream runs in its own thread."""
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "doa-agent", inbox)
    agent = DoaAgent(sensor_and_array(cfg)[0], counters)
    publisher = session.declare_publisher(keys.doa(cfg.site, cfg.sensor_id),
                                          congestion_control=zenoh.CongestionControl.BLOCK)
    frames: queue.Queue[Item] = queue.Queue(FRAME_QUEUE)
    done = threading.Event()
    pipeline = threading.Thread(target=_pump, args=(detections(cfg, stop, counters), frames, done),
                                name="doa-pipeline", daemon=True)
    pipeline.start()
    try:
        while not stop.is_set():
            while (envelope := inbox.get(0.0)) is not None:
                if envelope.query is not None:
                    presence.reply(envelope, counters.snapshot)
            try:
                item = frames.get(timeout=0.1)
            except queue.Empty:
                continue
            if isinstance(item, Exception):
                raise item
            if item is None:
                log.info("audio source ended after %d frames", counters.get("frames"))
                break
            publisher.put(encode(agent.frame(*item)))
    finally:
        done.set()
        deadline = time.monotonic() + PIPELINE_EXIT_S
        while pipeline.is_alive() and time.monotonic() < deadline:  # let it put its last frame and close
            try:
                frames.get(timeout=0.1)
            except queue.Empty:
                pipeline.join(timeout=0.1)
        publisher.undeclare()
        presence.close()
        inbox.close()


def main(cfg: DoaAgentConfig) -> int:
    _, array, _ = sensor_and_array(cfg)  # a bad scene, sensor or array stops start-up before zenoh is touched
    check_audio(cfg, array)  # so does a missing device or a file that does not fit the array
    serve(cfg, run)
    return 0

