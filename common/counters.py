"""Service counters and once-per-reason logging of rejected input."""

from __future__ import annotations

import logging
import threading
from collections import Counter
from collections.abc import Callable
from typing import Any, TypeVar

R = TypeVar("R")


class Counters:
    """Thread-safe named counters plus rejection reasons; each reason is logged once."""

    def __init__(self, logger: logging.Logger) -> None:
        self._log = logger
        self._lock = threading.Lock()
        self._counts: Counter[str] = Counter()
        self._rejected: Counter[str] = Counter()

    def inc(self, name: str, n: int = 1) -> None:
        with self._lock:
            self._counts[name] += n

    def reject(self, reason: str, key: str, detail: str) -> None:
        """Count a dropped input; the first of each reason is logged with its key."""
        with self._lock:
            self._rejected[reason] += 1
            first = self._rejected[reason] == 1
        if first:
            self._log.warning("dropped input on %s (%s): %s; further %r drops are only counted",
                              key, reason, detail, reason)

    def get(self, name: str) -> int:
        with self._lock:
            return self._counts[name]

    def rejected(self, reason: str) -> int:
        with self._lock:
            return self._rejected[reason]

    def snapshot(self) -> dict[str, object]:
        with self._lock:
            return {**dict(self._counts), "rejected": dict(self._rejected)}


def guarded(counters: Counters, name: str, fn: Callable[..., R], *args: Any) -> R | None:
    """``fn(*args)``, or None if it raised: a service never dies of its input.

    The exception is counted as ``errors_{name}`` and its first one per handler is logged with its
    traceback, so a bug shows without a flood of logs.
    """
    try:
        return fn(*args)
    except Exception:
        counters.inc(f"errors_{name}")
        if counters.get(f"errors_{name}") == 1:
            logging.getLogger("doanet").exception("handler %s raised; the service goes on (further errors "
                                                  "are only counted as errors_%s)", name, name)
        return None
