"""What never arrived: per-sensor gaps in ``DoaFrame.seq``, so published = received + missed.

zenoh drops a put silently while no route leads to a subscriber (a link being down, the fusion
restarting). Every agent numbers its frames 1, 2, ..., so the fusion can count what it missed: the gap
before each frame (a first frame numbered n means n - 1 were missed). A number that goes back means the
agent restarted (``seq_restarts``), and its count starts afresh. The state per sensor is two ints and the
number of sensors kept is bounded (the oldest is forgotten first), whatever ids arrive.
"""

from __future__ import annotations

from collections import OrderedDict

from doanet.common.counters import Counters

MAX_SENSORS = 4096


class SeqWatch:
    """Counts ``doas_missed`` and ``seq_restarts``; per sensor (received, missed) for the status."""

    def __init__(self, counters: Counters, max_sensors: int = MAX_SENSORS) -> None:
        self._counters = counters
        self._max = max_sensors
        self._last: OrderedDict[str, tuple[int, int, int]] = OrderedDict()  # sensor -> (last seq, received, missed)

    def see(self, sensor_id: str, seq: int) -> None:
        last, received, missed = self._last.get(sensor_id, (0, 0, 0))
        if seq <= last:  # the agent restarted (or an old duplicate): count from here
            self._counters.inc("seq_restarts")
            last = seq - 1
        gap = seq - last - 1
        if gap > 0:
            self._counters.inc("doas_missed", gap)
        self._last[sensor_id] = (seq, received + 1, missed + max(gap, 0))
        self._last.move_to_end(sensor_id)  # most recently heard last: the oldest is forgotten first
        if len(self._last) > self._max:
            self._last.popitem(last=False)

    def per_sensor(self, limit: int = 64) -> dict[str, dict[str, int]]:
        """The most recently heard ``limit`` sensors: their last seq, frames received and missed."""
        items = list(self._last.items())[-limit:]
        return {s: {"last_seq": v[0], "received": v[1], "missed": v[2]} for s, v in items}
