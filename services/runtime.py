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
import sys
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
from doanet.common.messages import MAX_PAYLOAD_BYTES
from doanet.common.zenoh_session import open_session

INBOX_SIZE = 200_000
# Bytes, not only count, bound the inbox: 200,000 maximal payloads would be 13 GB. 64 MiB holds seconds
# of a 500-sensor site (each DOA frame is ~100 B) and is what a flood can cost at most.
INBOX_BYTES = 64 * 1024 * 1024
# SIGTERM must end a service within 2 s whatever it is doing (a long computation, a session close that
# hangs): after this grace the process exits without waiting for its loop.
STOP_GRACE_S = 1.0
# zenoh runs callbacks on its own threads, which need the GIL: with the default 5 ms switch interval a
# loop busy localizing lets a callback in only every 5 ms, so a flood of small samples queues up inside
# zenoh, out of sight of the inbox's bounds. A shorter interval lets callbacks keep up.
SWITCH_INTERVAL_S = 0.0005
C = TypeVar("C", bound=ServiceConfig)
R = TypeVar("R")


def setup_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def stop_event(grace_s: float | None = STOP_GRACE_S) -> threading.Event:
    """An event set by SIGINT or SIGTERM, so loops end and sessions close cleanly.

    If the process is still running ``grace_s`` after the signal, a watchdog thread ends it with status 0
    (the stop was asked for; the log says it was forced); None: no watchdog.
    """
    stop = threading.Event()

    def _handler(signum: int, frame: FrameType | None) -> None:
        stop.set()
        if grace_s is not None:
            threading.Thread(target=_force_exit, args=(grace_s, 0), name="stop-watchdog",
                             daemon=True).start()

    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    return stop


def _force_exit(grace_s: float, code: int) -> None:
    time.sleep(grace_s)
    logging.getLogger("doanet").warning("still running %.1f s after the stop signal: exiting now", grace_s)
    logging.shutdown()
    os._exit(code)


def serve(cfg: C, run: Callable[[zenoh.Session, C, threading.Event], R]) -> R:
    """A service's life: logging, SIGINT/SIGTERM, one zenoh session (always closed), its ``run`` loop."""
    setup_logging(cfg.log_level)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    stop = stop_event()
    with open_session(cfg) as session:
        result = run(session, cfg, stop)
    if stop.is_set() and threading.current_thread() is threading.main_thread():
        # Stopped by a signal and the session is closed: skip the interpreter's teardown of every module
        # (seconds on a loaded machine, during which the stop watchdog is frozen like any daemon thread).
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    return result


@dataclass(frozen=True)
class Envelope:
    """One thing that arrived: a sample (``tag`` names its stream) or a status query."""

    tag: str
    key: str
    payload: bytes
    t_recv_ns: int
    query: Any = None


class Inbox:
    """A queue that zenoh callbacks fill and the service loop drains, bounded by count and by bytes.

    A payload larger than ``max_payload`` is dropped in the callback, before it is copied or queued
    (counted ``too_large``), so a huge message costs no more than a good one.
    """

    def __init__(self, counters: Counters, maxsize: int = INBOX_SIZE, max_bytes: int = INBOX_BYTES,
                 max_payload: int = MAX_PAYLOAD_BYTES) -> None:
        self._queue: queue.Queue[Envelope] = queue.Queue(maxsize)
        self._counters = counters
        self._declared: list[Any] = []
        self._max_bytes = max_bytes
        self._max_payload = max_payload
        self._bytes = 0
        self._lock = threading.Lock()

    @property
    def queued_bytes(self) -> int:
        return self._bytes

    def subscribe(self, session: zenoh.Session, key_expr: str, tag: str,
                  admit: Callable[[str], str | None] | None = None) -> Any:
        """Queue every sample on ``key_expr`` as ``tag``; ``admit(key)``, run in the callback, may name a
        reason to drop a sample before it is copied or queued (e.g. an unknown sensor on a full site)."""
        def _on_sample(sample: zenoh.Sample) -> None:
            key, size = str(sample.key_expr), len(sample.payload)
            if size > self._max_payload:
                self._counters.reject("too_large", key, f"{size} bytes, more than {self._max_payload}; dropped unread")
                return
            reason = admit(key) if admit is not None else None
            if reason is not None:
                self._counters.reject(reason, key, "dropped on arrival")
                return
            self.put(Envelope(tag, key, sample.payload.to_bytes(), time.time_ns()))

        subscriber = session.declare_subscriber(key_expr, _on_sample)
        self._declared.append(subscriber)
        return subscriber

    def unsubscribe(self, subscriber: Any) -> None:
        self._declared.remove(subscriber)
        subscriber.undeclare()

    def serve_queries(self, session: zenoh.Session, key_expr: str, tag: str = "status") -> None:
        def _on_query(query: zenoh.Query) -> None:
            self.put(Envelope(tag, str(query.key_expr), b"", time.time_ns(), query))

        self._declared.append(session.declare_queryable(key_expr, _on_query))

    def get(self, timeout_s: float) -> Envelope | None:
        try:
            envelope = self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None
        with self._lock:
            self._bytes -= len(envelope.payload)
        return envelope

    def close(self) -> None:
        for entity in self._declared:
            entity.undeclare()
        self._declared.clear()

    def put(self, envelope: Envelope) -> None:
        """Queue one envelope, as the callbacks do (or count it ``inbox_full``)."""
        size = len(envelope.payload)
        with self._lock:
            full = self._bytes + size > self._max_bytes
            if not full:
                self._bytes += size
        try:
            if full:
                raise queue.Full
            self._queue.put_nowait(envelope)
        except queue.Full:
            if not full:
                with self._lock:
                    self._bytes -= size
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
