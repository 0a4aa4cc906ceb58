"""Service counters and once-per-reason logging of rejected input."""

from __future__ import annotations

import logging
import threading
from collections import Counter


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
