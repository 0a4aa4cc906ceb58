"""Shared fixtures: a real zenoh router on a free loopback port, and sessions connected to it."""

from __future__ import annotations

import json
import queue
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from doanet.services.sim.launcher import free_port


def zenoh_config(mode: str, *, listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    return conf


@pytest.fixture
def router_endpoint() -> Iterator[str]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(zenoh_config("router", listen=endpoint)):
        yield endpoint


@pytest.fixture
def client(router_endpoint: str) -> Iterator[zenoh.Session]:
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        yield session


class Collector:
    """Collects samples of a key expression; ``wait_for`` returns once a predicate holds (no fixed sleeps)."""

    def __init__(self, session: zenoh.Session, key_expr: str, decode: Callable[[bytes], Any]) -> None:
        self._queue: queue.Queue[Any] = queue.Queue()
        self.items: list[Any] = []
        self._sub = session.declare_subscriber(key_expr, lambda s: self._queue.put(decode(s.payload.to_bytes())))

    def wait_for(self, predicate: Callable[[list[Any]], bool], timeout_s: float) -> list[Any]:
        deadline = time.monotonic() + timeout_s
        while not predicate(self.items):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"condition not met within {timeout_s} s; got {len(self.items)} items")
            try:
                self.items.append(self._queue.get(timeout=min(remaining, 0.2)))
            except queue.Empty:
                pass
        return self.items

    def close(self) -> None:
        self._sub.undeclare()


@pytest.fixture
def collect(client: zenoh.Session) -> Iterator[Callable[[str, Callable[[bytes], Any]], Collector]]:
    made: list[Collector] = []

    def _make(key_expr: str, decode: Callable[[bytes], Any]) -> Collector:
        c = Collector(client, key_expr, decode)
        made.append(c)
        return c

    yield _make
    for c in made:
        c.close()
