"""Each sensor's clock offset, measured from arrival times against capture stamps. No zenoh, no clock.

For every DOA frame, ``lag = arrival - capture`` is the sensor's clock error (negative when its clock is
ahead) plus transport and processing latency. Frames are binned by capture stamp into epochs (1 s); the
lowest lag of an epoch keeps the clock error plus the *minimum* latency and drops queueing spikes. Sensors
of one site run the same pipeline, so their minimum latencies agree: a sensor's offset is the upper median
of all sensors' lowest lags *of the same epoch* minus its own, i.e. how far its clock is ahead of the
site's (ms in status). Comparing one epoch across sensors makes a lag that drifts alike for everyone (a
replay played faster than recorded) cancel. The epoch compared is the newest one most sensors have
finished; the upper median leans towards sensors that are behind, because a sensor ahead is what would
push the grouping watermark and make every other sensor's frames late.

* A sensor with no finished epoch shared by at least two sensors and half of them (or with fewer than
  ``min_samples`` frames) is on probation: its frames are measured but not used, so a new id, or a
  clock far ahead, holds no group before it is known. A lone sensor is never measured (nor fused).
* An offset beyond ``max_offset`` (either way), or epochs far from everyone else's, refuses the sensor.
* An offset beyond ``deadband`` is compensated: the sensor's stamps (DOAs and poses, one robot's clock)
  are shifted by it. Smaller offsets are jitter and are left alone, so a replay reproduces the live run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

MS = 1_000_000


@dataclass(frozen=True)
class ClockSettings:
    """How offsets are measured and judged; times in ns. ``epochs``: finished epochs kept per sensor."""

    epoch_ns: int = 1000 * MS
    epochs: int = 5
    min_samples: int = 5
    deadband_ns: int = 20 * MS
    max_offset_ns: int = 500 * MS


@dataclass
class _Sensor:
    epoch: int
    low_ns: int
    frames: int = 1
    done: dict[int, int] = field(default_factory=dict)  # finished epoch -> its lowest lag


class Clocks:
    """Per-sensor epoch minima of the lag and the offsets and verdicts drawn from them."""

    def __init__(self, settings: ClockSettings | None = None) -> None:
        self.settings = settings or ClockSettings()
        self._sensors: dict[str, _Sensor] = {}
        self._offsets: dict[str, int | None] = {}

    def observe(self, sensor_id: str, t_ns: int, arrival_ns: int) -> None:
        """One frame's capture stamp and arrival time (receiver clock)."""
        lag, epoch = arrival_ns - t_ns, t_ns // self.settings.epoch_ns
        s = self._sensors.get(sensor_id)
        if s is None:
            self._sensors[sensor_id] = _Sensor(epoch, lag)
            self._offsets[sensor_id] = None
            return
        s.frames += 1
        if epoch == s.epoch:
            s.low_ns = min(s.low_ns, lag)
        elif epoch > s.epoch:
            s.done[s.epoch] = s.low_ns
            for old in sorted(s.done)[:-self.settings.epochs]:
                del s.done[old]
            s.epoch, s.low_ns = epoch, lag
            self._update()

    def _update(self) -> None:
        """Offsets of every sensor against the newest epoch most sensors have finished."""
        latest = sorted(max(s.done) for s in self._sensors.values() if s.done)
        site_epoch = latest[len(latest) // 2]
        by_epoch: dict[int, list[int]] = {}
        for s in self._sensors.values():
            for epoch, low in s.done.items():
                by_epoch.setdefault(epoch, []).append(low)
        quorum = max(2, (len(latest) + 1) // 2)  # no sensor is measured against itself alone
        for sensor_id, s in self._sensors.items():
            mine = [e for e in s.done if e <= site_epoch and len(by_epoch[e]) >= quorum]
            if not mine:
                far = bool(s.done) and min(s.done) > site_epoch + 1
                self._offsets[sensor_id] = 10 * self.settings.max_offset_ns if far else None
                continue
            lows = sorted(by_epoch[max(mine)])
            self._offsets[sensor_id] = lows[len(lows) // 2] - s.done[max(mine)]

    def offset_ns(self, sensor_id: str) -> int | None:
        """How far ``sensor_id``'s clock is ahead of the site's (ns); None while on probation."""
        s = self._sensors.get(sensor_id)
        if s is None or s.frames < self.settings.min_samples:
            return None
        return self._offsets.get(sensor_id)

    def verdict(self, sensor_id: str) -> str:
        """"ok", "clock_probation" (not measured yet) or "clock_skew" (offset beyond the bound)."""
        offset = self.offset_ns(sensor_id)
        if offset is None:
            return "clock_probation"
        return "clock_skew" if abs(offset) > self.settings.max_offset_ns else "ok"

    def correct(self, sensor_id: str, t_ns: int) -> int:
        """``t_ns`` on the site's clock: shifted by the sensor's offset when it exceeds the deadband."""
        offset = self.offset_ns(sensor_id)
        if offset is None or abs(offset) <= self.settings.deadband_ns:
            return t_ns
        return t_ns - offset

    def forget(self, sensor_id: str) -> None:
        self._sensors.pop(sensor_id, None)
        self._offsets.pop(sensor_id, None)

    def report_ms(self) -> dict[str, float]:
        """Every measured sensor's offset in ms (positive: ahead), for the status reply."""
        return {s: round(o / MS, 1) for s, o in sorted(self._offsets.items()) if o is not None}

    def __len__(self) -> int:
        return len(self._sensors)
