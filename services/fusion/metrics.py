"""Latency percentiles over the most recent samples, for the status query."""

from __future__ import annotations

import gc
import threading
import time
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


class Collections:
    """The garbage collector's full (generation 2) collections while installed: how many, the longest (ms).

    A full collection stops the service loop for as long as it takes to visit every tracked object; at
    hundreds of sensors that was a latency tail of its own (``freeze`` keeps start-up objects out of it).
    """

    def __init__(self) -> None:
        self.count = 0
        self.max_ms = 0.0
        self._started = 0.0
        gc.callbacks.append(self._on_collect)

    @staticmethod
    def freeze() -> None:
        """Move every object alive now (modules, settings, the loop's own objects) to the permanent generation:
        later collections visit only what was made since, a few ms instead of tens at 500 sensors."""
        gc.collect()
        gc.freeze()

    def _on_collect(self, phase: str, info: dict[str, int]) -> None:
        if info.get("generation") != 2:
            return
        if phase == "start":
            self._started = time.perf_counter()
        else:
            self.count += 1
            self.max_ms = max(self.max_ms, (time.perf_counter() - self._started) * 1e3)

    def summary(self) -> dict[str, float | int]:
        return {"frozen_objects": gc.get_freeze_count(), "full_collections": self.count,
                "full_max_ms": round(self.max_ms, 3)}

    def close(self) -> None:
        if self._on_collect in gc.callbacks:
            gc.callbacks.remove(self._on_collect)
