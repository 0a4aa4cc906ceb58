"""The shared service shell: an inbox bounded by bytes and payload size, and handlers that cannot kill a loop."""

from __future__ import annotations

import logging
import time

import zenoh

from doanet.common.counters import Counters, guarded
from doanet.services.runtime import Inbox


def _wait(predicate: object, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():  # type: ignore[operator]
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.02)


def test_the_inbox_drops_oversized_payloads_unread_and_holds_a_byte_budget(client: zenoh.Session) -> None:
    counters = Counters(logging.getLogger("test"))
    inbox = Inbox(counters, max_bytes=10_000, max_payload=4_000)
    inbox.subscribe(client, "doanet/lab/doa/*", "doa", lambda key: "refused" if key.endswith("/bad") else None)
    deadline = time.monotonic() + 20
    while inbox.get(0.05) is None:  # the subscription has reached the router once a probe comes back
        assert time.monotonic() < deadline, "the subscription never reached the router"
        client.put("doanet/lab/doa/probe", b"p")
    while inbox.get(0.3) is not None:
        pass
    client.put("doanet/lab/doa/a", b"x" * 5_000)  # too large
    client.put("doanet/lab/doa/bad", b"x")  # refused by the admit hook
    for _ in range(5):
        client.put("doanet/lab/doa/a", b"y" * 3_000)  # 3 fit in 10,000 bytes, 2 overflow
    _wait(lambda: counters.rejected("inbox_full") == 2)
    assert counters.rejected("too_large") == 1 and counters.rejected("refused") == 1
    assert inbox.queued_bytes == 9_000
    got = [inbox.get(1.0) for _ in range(3)]
    assert all(e is not None and len(e.payload) == 3_000 for e in got) and inbox.queued_bytes == 0
    client.put("doanet/lab/doa/a", b"z" * 3_000)  # the budget is free again
    _wait(lambda: inbox.queued_bytes == 3_000)
    inbox.close()


def test_a_raising_handler_is_counted_and_logged_once(caplog: object) -> None:
    counters = Counters(logging.getLogger("test"))

    def boom(x: int) -> int:
        raise ZeroDivisionError(x)
    assert [guarded(counters, "doa", boom, i) for i in range(3)] == [None] * 3
    assert guarded(counters, "doa", lambda: 7) == 7
    assert counters.get("errors_doa") == 3
    assert sum("handler doa raised" in r.getMessage() for r in caplog.records) == 1  # type: ignore[attr-defined]
