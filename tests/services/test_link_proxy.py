"""The link proxy (services/tools/link_proxy.py) against a plain echo server on loopback."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import pytest

from doanet.services.tools.link_proxy import LinkProxy


@pytest.fixture
def echo() -> Iterator[int]:
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(0.2)
    stop = threading.Event()

    def _serve_one(conn: socket.socket) -> None:
        with conn:
            while data := conn.recv(4096):
                conn.sendall(data)

    def _accept() -> None:
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            threading.Thread(target=_serve_one, args=(conn,), daemon=True).start()

    thread = threading.Thread(target=_accept, daemon=True)
    thread.start()
    yield int(server.getsockname()[1])
    stop.set()
    thread.join()
    server.close()


@pytest.fixture
def proxy(echo: int) -> Iterator[LinkProxy]:
    p = LinkProxy("127.0.0.1", echo, seed=1).start()
    yield p
    p.stop()


def _round_trip(port: int, payload: bytes = b"ping", timeout_s: float = 5.0) -> tuple[bytes, float]:
    """Send and read the echo back; (b"", t) when the proxy closed the connection."""
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=timeout_s) as s:
        s.sendall(payload)
        got = b""
        while len(got) < len(payload):
            try:
                data = s.recv(4096)
            except ConnectionResetError:
                data = b""
            if not data:
                break
            got += data
    return got, time.monotonic() - t0


def test_forwards_and_delays_both_ways(proxy: LinkProxy) -> None:
    assert _round_trip(proxy.port, b"x" * 100_000)[0] == b"x" * 100_000
    proxy.impair(delay_s=0.15)
    got, took = _round_trip(proxy.port)
    assert got == b"ping" and took >= 0.3  # 0.15 s each way
    proxy.impair(delay_s=0.0, stall_p=1.0, stall_s=0.2)
    got, took = _round_trip(proxy.port)
    assert got == b"ping" and took >= 0.4 and proxy.stats.stalls >= 2


def test_drops_cuts_and_restores(proxy: LinkProxy) -> None:
    proxy.impair(close_p=1.0)
    assert _round_trip(proxy.port)[0] == b"" and proxy.stats.closed_by_drop == 1
    proxy.impair(close_p=0.0)
    with socket.create_connection(("127.0.0.1", proxy.port), timeout=5.0) as open_conn:
        open_conn.sendall(b"a")
        assert open_conn.recv(1) == b"a"
        proxy.cut()
        assert open_conn.recv(1) == b""  # an open connection is closed by the cut
    assert _round_trip(proxy.port)[0] == b"" and proxy.stats.refused >= 1  # and new ones are refused
    proxy.restore()
    assert _round_trip(proxy.port)[0] == b"ping"
    (start, end), = [d for d in proxy.stats.down if d[1] is None or d[1] > d[0]]
    assert end is not None and end > start
