"""A userspace TCP proxy that makes a link bad on purpose: delay, stalls, drops, cuts (asyncio).

This kernel has network namespaces but no ``netem``, so tests put this proxy between two zenoh routers.
Every chunk read from one side is written to the other ``delay_s`` later (both directions, order kept).
Loss on a TCP link shows as a stall (retransmissions), so ``stall_p`` holds a connection's forwarding
for ``stall_s`` with that probability per chunk; ``close_p`` closes the connection instead (a dropped
link: zenoh reconnects). ``cut()`` closes every connection and refuses new ones until ``restore()``.
``down`` records every interval the link was cut or a connection closed, for accounting.

``LinkProxy`` runs its own event loop in a thread; its methods are safe to call from any thread.
"""

from __future__ import annotations

import asyncio
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

CHUNK = 65536


@dataclass
class Impairment:
    """How bad the link is now; change it through ``LinkProxy.impair``."""

    delay_s: float = 0.0
    stall_p: float = 0.0
    stall_s: float = 0.0
    close_p: float = 0.0


@dataclass
class LinkStats:
    connections: int = 0
    refused: int = 0
    closed_by_drop: int = 0
    stalls: int = 0
    bytes_forwarded: int = 0
    down: list[tuple[float, float | None]] = field(default_factory=list)  # monotonic (start, end) intervals


class LinkProxy:
    """Forward ``listen_host:listen_port`` to ``target_host:target_port`` through a bad link."""

    def __init__(self, target_host: str, target_port: int, listen_host: str = "127.0.0.1", listen_port: int = 0,
                 seed: int = 0) -> None:
        self.target = (target_host, target_port)
        self.listen = (listen_host, listen_port)
        self.impairment = Impairment()
        self.stats = LinkStats()
        self._rng = random.Random(seed)
        self._cut = False
        self._conns: set[asyncio.StreamWriter] = set()
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, name="link-proxy", daemon=True)

    @property
    def port(self) -> int:
        return self.listen[1]

    def start(self) -> LinkProxy:
        self._thread.start()
        asyncio.run_coroutine_threadsafe(self._serve(), self._loop).result(10.0)
        return self

    def stop(self) -> None:
        self._call(self._close_all)
        if self._server is not None:
            self._loop.call_soon_threadsafe(self._server.close)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5.0)

    def impair(self, **changes: float) -> None:
        """Set ``delay_s``, ``stall_p``, ``stall_s``, ``close_p`` (the others stay)."""
        def _apply() -> None:
            for name, value in changes.items():
                if not hasattr(self.impairment, name):
                    raise AttributeError(f"no impairment {name!r}")
                setattr(self.impairment, name, float(value))
        self._call(_apply)

    def cut(self) -> None:
        """Close every connection and refuse new ones until ``restore``."""
        def _cut() -> None:
            self._cut = True
            self.stats.down.append((time.monotonic(), None))
            self._close_all()
        self._call(_cut)

    def drop(self) -> None:
        """Close every connection once (a link that drops and comes straight back)."""
        def _drop() -> None:
            now = time.monotonic()
            self.stats.down.append((now, now))
            self.stats.closed_by_drop += 1
            self._close_all()
        self._call(_drop)

    def restore(self) -> None:
        def _restore() -> None:
            self._cut = False
            if self.stats.down and self.stats.down[-1][1] is None:
                self.stats.down[-1] = (self.stats.down[-1][0], time.monotonic())
        self._call(_restore)

    def _call(self, fn: Callable[[], None]) -> None:
        asyncio.run_coroutine_threadsafe(self._run(fn), self._loop).result(10.0)

    async def _run(self, fn: Callable[[], None]) -> None:
        fn()

    async def _serve(self) -> None:
        self._server = await asyncio.start_server(self._accept, *self.listen)
        self.listen = (self.listen[0], int(self._server.sockets[0].getsockname()[1]))

    def _close_all(self) -> None:
        for writer in list(self._conns):
            writer.close()
        self._conns.clear()

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._cut:
            self.stats.refused += 1
            writer.close()
            return
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.target)
        except OSError:
            self.stats.refused += 1
            writer.close()
            return
        self.stats.connections += 1
        self._conns.update((writer, up_writer))
        pair = (writer, up_writer)
        await asyncio.gather(self._pipe(reader, up_writer, pair), self._pipe(up_reader, writer, pair))

    async def _pipe(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                    pair: tuple[asyncio.StreamWriter, asyncio.StreamWriter]) -> None:
        """Copy one direction; a queue releases each chunk ``delay_s`` after it was read, in order."""
        chunks: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()
        sender = asyncio.ensure_future(self._send(chunks, writer, pair))
        try:
            while data := await reader.read(CHUNK):
                chunks.put_nowait((time.monotonic() + self.impairment.delay_s, data))
        except (ConnectionError, OSError):
            pass
        finally:
            chunks.put_nowait((0.0, b""))
            await sender

    async def _send(self, chunks: asyncio.Queue[tuple[float, bytes]], writer: asyncio.StreamWriter,
                    pair: tuple[asyncio.StreamWriter, asyncio.StreamWriter]) -> None:
        try:
            while True:
                release, data = await chunks.get()
                if not data:
                    break
                await asyncio.sleep(max(0.0, release - time.monotonic()))
                if self._rng.random() < self.impairment.close_p:
                    self.stats.closed_by_drop += 1
                    now = time.monotonic()
                    self.stats.down.append((now, now))
                    break
                if self._rng.random() < self.impairment.stall_p:
                    self.stats.stalls += 1
                    await asyncio.sleep(self.impairment.stall_s)
                writer.write(data)
                await writer.drain()
                self.stats.bytes_forwarded += len(data)
        except (ConnectionError, OSError):
            pass
        finally:
            for w in pair:  # one side gone: the link is gone, as TCP through a dead path would be
                w.close()
                self._conns.discard(w)
