"""What every service shell shares: logging, stop signals, an inbox fed by zenoh, presence.

Zenoh callbacks only enqueue (they never block and never call zenoh); the
service's own loop takes envelopes out of the ``Inbox`` and handles them,
including status queries, which it answers from that loop.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import re
import signal
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import FrameType
from typing import Any, TypeVar

import zenoh

from doanet.common import keys
from doanet.common.config import ServiceConfig
from doanet.common.counters import Counters
from doanet.common.zenoh_session import open_session

INBOX_SIZE = 200_000
C = TypeVar("C", bound=ServiceConfig)
R = TypeVar("R")


def setup_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def stop_event() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so loops end and sessions close cleanly."""
    stop = threading.Event()

    def _handler(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    return stop


def serve(cfg: C, run: Callable[[zenoh.Session, C, threading.Event], R]) -> R:
    """A service's life: logging, SIGINT/SIGTERM, one zenoh session (always closed), its ``run`` loop."""
    setup_logging(cfg.log_level)
    stop = stop_event()
    with open_session(cfg) as session:
        return run(session, cfg, stop)


@dataclass(frozen=True)
class Envelope:
    """One thing that arrived: a sample (``tag`` names its stream) or a status query."""

    tag: str
    key: str
    payload: bytes
    t_recv_ns: int
    query: Any = None


class Inbox:
    """A bounded queue that zenoh callbacks fill and the service loop drains."""

    def __init__(self, counters: Counters, maxsize: int = INBOX_SIZE) -> None:
        self._queue: queue.Queue[Envelope] = queue.Queue(maxsize)
        self._counters = counters
        self._declared: list[Any] = []

    def subscribe(self, session: zenoh.Session, key_expr: str, tag: str) -> None:
        def _on_sample(sample: zenoh.Sample) -> None:
            self._put(Envelope(tag, str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))

        self._declared.append(session.declare_subscriber(key_expr, _on_sample))

    def serve_queries(self, session: zenoh.Session, key_expr: str, tag: str = "status") -> None:
        def _on_query(query: zenoh.Query) -> None:
            self._put(Envelope(tag, str(query.key_expr), b"", time.time_ns(), query))

        self._declared.append(session.declare_queryable(key_expr, _on_query))

    def get(self, timeout_s: float) -> Envelope | None:
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def close(self) -> None:
        for entity in self._declared:
            entity.undeclare()
        self._declared.clear()

    def _put(self, envelope: Envelope) -> None:
        try:
            self._queue.put_nowait(envelope)
        except queue.Full:
            self._counters.reject("inbox_full", envelope.key, "service loop is behind; input dropped")


# Settings named in a service's start-up line when it has them (what it serves and how).
_DESCRIBED = ("robot_id", "source", "method", "array", "dims", "scene", "file")


def default_service_id(cfg: ServiceConfig, role: str) -> str:
    """``service_id`` if set, else the sensor or robot the service serves, else ``ROLE-HOST-PID``.

    The key already holds the role (``alive/doa-agent/kinect-sw``), so agents started by hand as the README
    shows are told apart, and the fusion hears of ``sensor kinect-sw left``.
    """
    subject = cfg.service_id or getattr(cfg, "sensor_id", "") or getattr(cfg, "robot_id", "")
    if subject:
        return str(subject)
    host = re.sub(r"[^A-Za-z0-9_.-]", "-", socket.gethostname().split(".")[0]) or "host"
    return f"{role}-{host}-{os.getpid()}"


def startup_line(cfg: ServiceConfig, role: str, service_id: str) -> str:
    """One line saying who started, where, and on what: role, id, site, zenoh mode and endpoints, source."""
    endpoints = ", ".join([*(f"connect {e}" for e in cfg.connect), *(f"listen {e}" for e in cfg.listen)])
    if cfg.zenoh_config:
        endpoints = ", ".join(filter(None, [endpoints, f"config {cfg.zenoh_config}"]))
    shown = [n for n in _DESCRIBED if not (n == "robot_id" and hasattr(cfg, "sensor_id"))]  # the id says it
    details = [f"{n}={getattr(cfg, n)}" for n in shown if getattr(cfg, n, "") not in ("", None)]
    return (f"{role} {service_id} started: site {cfg.site}, {cfg.mode} ({endpoints or 'no endpoints'})"
            + (f", {' '.join(details)}" if details else ""))


class Presence:
    """A service's liveliness token and status queryable on ``doanet/{site}/alive|status/{role}/{id}``.

    Every service makes one as it starts, so this is where the start-up line is logged.
    """

    def __init__(self, session: zenoh.Session, cfg: ServiceConfig, role: str, inbox: Inbox) -> None:
        self.role = role
        self.service_id = default_service_id(cfg, role)
        logging.getLogger(f"doanet.{role}").info("%s", startup_line(cfg, role, self.service_id))
        self.status_key = keys.status(cfg.site, role, self.service_id)
        self._token = session.liveliness().declare_token(keys.alive(cfg.site, role, self.service_id))
        inbox.serve_queries(session, self.status_key)
        self._started = time.time()

    def reply(self, envelope: Envelope, status: Callable[[], dict[str, object]]) -> None:
        """Answer a status query with this service's counters as JSON."""
        body = {"role": self.role, "id": self.service_id, "uptime_s": round(time.time() - self._started, 3),
                **status()}
        envelope.query.reply(self.status_key, json.dumps(body).encode())

    def close(self) -> None:
        self._token.undeclare()
