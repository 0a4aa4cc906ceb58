"""Grouping DOA frames of different sensors that belong to one acoustic instant.

A group opens at the earliest pending frame time ``t0`` and takes, per sensor,
the first frame with ``t0 <= t < t0 + window``. The window allows for sound's
travel across the site (343 m/s) plus capture jitter. A group is closed once
``latency`` has passed beyond its window, so frames may arrive late or out of
order up to that latency; a frame older than a closed group's window is late.
"""

from __future__ import annotations

from common.messages import DoaFrame

SPEED_OF_SOUND_M_S = 343.0


def window_for_site(site_extent_m: float, jitter_s: float) -> float:
    """Grouping window (s) for sensors up to ``site_extent_m`` apart and the given capture jitter."""
    return site_extent_m / SPEED_OF_SOUND_M_S + jitter_s


class Grouper:
    """Collects frames and releases complete groups; each frame is used at most once."""

    def __init__(self, window_ns: int, latency_ns: int) -> None:
        self.window_ns = window_ns
        self.latency_ns = latency_ns
        self._pending: list[DoaFrame] = []
        self._closed_until_ns: int | None = None

    def add(self, frame: DoaFrame) -> bool:
        """Queue a frame; False (and not queued) if its window was already closed."""
        if self._closed_until_ns is not None and frame.t_ns < self._closed_until_ns:
            return False
        self._pending.append(frame)
        return True

    def pop_ready(self, now_ns: int) -> list[list[DoaFrame]]:
        """Every group whose window plus latency has passed at ``now_ns``, oldest first."""
        groups = []
        self._pending.sort(key=lambda f: (f.t_ns, f.sensor_id, f.seq))
        while self._pending:
            t0 = self._pending[0].t_ns
            if now_ns < t0 + self.window_ns + self.latency_ns:
                break
            group: dict[str, DoaFrame] = {}
            rest = []
            for frame in self._pending:
                if frame.t_ns < t0 + self.window_ns and frame.sensor_id not in group:
                    group[frame.sensor_id] = frame
                else:
                    rest.append(frame)
            self._pending = rest
            self._closed_until_ns = t0 + self.window_ns
            groups.append(sorted(group.values(), key=lambda f: f.sensor_id))
        return groups

    def __len__(self) -> int:
        return len(self._pending)
