"""Bounds on what the fusion keeps per sensor: a cap on sensors per site and expiry of the silent. No zenoh.

Any message makes its sensor known, so without a cap 20,000 made-up ids would each keep a pose history,
a grouping watermark and a clock window forever. ``SensorTable`` admits at most ``max_sensors`` ids; an
id silent for ``expiry_ns`` of the receiver's time (arrival times, not stamps a sender chooses) is
dropped, and the caller forgets everything it kept for it. A new id while the table is full is refused
(the caller counts it), so the sensors already known keep working during a flood of new ids.
"""

from __future__ import annotations

from collections import OrderedDict


class SensorTable:
    """Known sensor ids and when each was last heard (receiver clock, ns), least recent first."""

    def __init__(self, max_sensors: int, expiry_ns: int) -> None:
        self.max_sensors = max_sensors
        self.expiry_ns = expiry_ns
        self._last: OrderedDict[str, int] = OrderedDict()
        self.version = 0  # counts the changes of the set of ids (a caller compares it, not the sets)

    def admit(self, sensor_id: str, arrival_ns: int) -> bool:
        """Note that ``sensor_id`` spoke at ``arrival_ns``; False if it is new and the table is full."""
        last = self._last.get(sensor_id)
        if last is not None:
            self._last.move_to_end(sensor_id)
            if arrival_ns > last:
                self._last[sensor_id] = arrival_ns
            return True
        if len(self._last) >= self.max_sensors:
            return False
        self.version += 1
        self._last[sensor_id] = arrival_ns
        return True

    def expire(self, now_ns: int) -> list[str]:
        """Drop and return the ids not heard from within ``expiry_ns`` before ``now_ns``."""
        gone = []
        while self._last:
            sensor_id, last = next(iter(self._last.items()))
            if last >= now_ns - self.expiry_ns:
                break
            del self._last[sensor_id]
            gone.append(sensor_id)
            self.version += 1
        return gone

    def ids(self) -> list[str]:
        return list(self._last)

    def __contains__(self, sensor_id: object) -> bool:
        return sensor_id in self._last

    def __len__(self) -> int:
        return len(self._last)
