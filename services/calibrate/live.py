"""Live pairs: a sensor's ``DoaFrame`` s and ``SensorPose`` s (from a checkerboard pose-agent) off zenoh."""

from __future__ import annotations

import logging
import threading
import time

import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode
from doanet.common.counters import Counters
from doanet.common.messages import DoaFrame, SensorPose
from doanet.services.calibrate.pairs import Pairer
from doanet.services.runtime import Inbox

log = logging.getLogger("doanet.calibrate")


def collect(session: zenoh.Session, site: str, pairer: Pairer, duration_s: float, stop: threading.Event,
            max_pairs: int = 0) -> Counters:
    """Feed ``pairer`` from ``doa/{sensor}`` and ``pose/{sensor}`` for ``duration_s`` (or ``max_pairs`` pairs)."""
    counters = Counters(log)
    inbox = Inbox(counters)
    inbox.subscribe(session, keys.doa(site, pairer.sensor_id), "doa")
    inbox.subscribe(session, keys.pose(site, pairer.sensor_id), "pose")
    deadline = time.monotonic() + duration_s
    try:
        while not stop.is_set() and time.monotonic() < deadline and not (max_pairs and len(pairer.pairs) >= max_pairs):
            envelope = inbox.get(min(0.2, max(0.0, deadline - time.monotonic())))
            if envelope is None:
                continue
            try:
                if envelope.tag == "doa":
                    pairer.add_doa(decode(envelope.payload, DoaFrame))
                    counters.inc("doa_frames")
                else:
                    msg = decode(envelope.payload, SensorPose)
                    pairer.add_pose(msg)
                    counters.inc(f"poses_{msg.source}")  # the report shows whether they were checkerboard poses
            except DecodeError as exc:
                counters.reject(exc.reason, envelope.key, exc.detail)
    finally:
        inbox.close()
    pairer.finish()
    return counters
