"""Latency percentiles over the most recent samples, for the status query."""

from __future__ import annotations

import threading
from collections import deque

import numpy as np


class Percentiles:
    """The last ``size`` samples of one quantity (e.g. milliseconds) and their p50/p90/p99/max."""

    def __init__(self, size: int = 5000) -> None:
        self._values: deque[float] = deque(maxlen=size)
        self._lock = threading.Lock()
        self.count = 0

    def add(self, value: float) -> None:
        with self._lock:
            self._values.append(value)
            self.count += 1

    def summary(self) -> dict[str, float | int | None]:
        with self._lock:
            values = np.array(self._values, dtype=float)
        if not len(values):
            return {"n": 0, "p50": None, "p90": None, "p99": None, "max": None}
        p50, p90, p99 = np.percentile(values, [50, 90, 99])
        return {"n": len(values), "p50": round(float(p50), 3), "p90": round(float(p90), 3),
                "p99": round(float(p99), 3), "max": round(float(values.max()), 3)}
