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

import bisect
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
    measured: tuple[int, int | None] | None = None  # (site version, offset) of the last measurement


class Clocks:
    """Per-sensor epoch minima of the lag and the offsets and verdicts drawn from them.

    Every frame asks for its sensor's offset, and every sensor finishes an epoch once a second, so the
    site-wide figures an offset is drawn from are kept up to date as epochs finish (per epoch the sorted
    lowest lags, per newest finished epoch how many sensors have it) and each offset is read off them when
    asked: the cost per frame does not grow with the number of sensors. A sensor's offset changes only when
    those figures do (its own epochs are among them), so it is kept with their version and measured again
    only after a change: once per sensor and second, not per frame.
    """

    def __init__(self, settings: ClockSettings | None = None) -> None:
        self.settings = settings or ClockSettings()
        self._sensors: dict[str, _Sensor] = {}
        self._lows: dict[int, list[int]] = {}  # finished epoch -> every sensor's lowest lag in it, sorted
        self._latest: dict[int, int] = {}  # newest finished epoch of a sensor -> how many sensors
        self._site_epoch: int | None = None  # cached; None after a change
        self._version = 0  # counts the changes of the site-wide figures

    def observe(self, sensor_id: str, t_ns: int, arrival_ns: int) -> None:
        """One frame's capture stamp and arrival time (receiver clock)."""
        lag, epoch = arrival_ns - t_ns, t_ns // self.settings.epoch_ns
        s = self._sensors.get(sensor_id)
        if s is None:
            self._sensors[sensor_id] = _Sensor(epoch, lag)
            return
        s.frames += 1
        if epoch == s.epoch:
            s.low_ns = min(s.low_ns, lag)
        elif epoch > s.epoch:
            self._withdraw(s)
            s.done[s.epoch] = s.low_ns
            for old in sorted(s.done)[:-self.settings.epochs]:
                del s.done[old]
            s.epoch, s.low_ns = epoch, lag
            self._enter(s)

    def _enter(self, s: _Sensor) -> None:
        """Add a sensor's finished epochs to the site-wide figures."""
        for epoch, low in s.done.items():
            bisect.insort(self._lows.setdefault(epoch, []), low)
        if s.done:
            newest = max(s.done)
            self._latest[newest] = self._latest.get(newest, 0) + 1
        self._changed()

    def _withdraw(self, s: _Sensor) -> None:
        """Take a sensor's finished epochs out of the site-wide figures (before they change, or it goes)."""
        for epoch, low in s.done.items():
            lows = self._lows[epoch]
            del lows[bisect.bisect_left(lows, low)]
            if not lows:
                del self._lows[epoch]
        if s.done:
            newest = max(s.done)
            self._latest[newest] -= 1
            if not self._latest[newest]:
                del self._latest[newest]
        self._changed()

    def _changed(self) -> None:
        self._site_epoch = None
        self._version += 1

    def _site(self) -> tuple[int, int] | None:
        """The newest epoch most sensors have finished (the upper median of each sensor's newest), and the
        quorum of sensors an epoch needs to measure against; None before any sensor finished one."""
        if not self._latest:
            return None
        n = sum(self._latest.values())
        if self._site_epoch is None:
            seen = 0
            for epoch in sorted(self._latest):
                seen += self._latest[epoch]
                if seen > n // 2:
                    self._site_epoch = epoch
                    break
        assert self._site_epoch is not None
        return self._site_epoch, max(2, (n + 1) // 2)  # no sensor is measured against itself alone

    def _offset(self, s: _Sensor) -> int | None:
        """The sensor's offset: measured again only if the site-wide figures changed since it last was."""
        if s.measured is None or s.measured[0] != self._version:
            s.measured = (self._version, self._measure(s))
        return s.measured[1]

    def _measure(self, s: _Sensor) -> int | None:
        """The upper median of the lowest lags of the sensor's newest epoch shared by a quorum, minus its own."""
        site = self._site()
        if site is None or not s.done:
            return None
        site_epoch, quorum = site
        mine = [e for e in s.done if e <= site_epoch and len(self._lows[e]) >= quorum]
        if not mine:
            far = min(s.done) > site_epoch + 1
            return 10 * self.settings.max_offset_ns if far else None
        lows = self._lows[max(mine)]
        return lows[len(lows) // 2] - s.done[max(mine)]

    def offset_ns(self, sensor_id: str) -> int | None:
        """How far ``sensor_id``'s clock is ahead of the site's (ns); None while on probation."""
        s = self._sensors.get(sensor_id)
        if s is None or s.frames < self.settings.min_samples:
            return None
        return self._offset(s)

    def verdict(self, sensor_id: str) -> str:
        """"ok", "clock_probation" (not measured yet) or "clock_skew" (offset beyond the bound)."""
        return self.judge(self.offset_ns(sensor_id))

    def correct(self, sensor_id: str, t_ns: int) -> int:
        """``t_ns`` on the site's clock: shifted by the sensor's offset when it exceeds the deadband."""
        return self.shift(self.offset_ns(sensor_id), t_ns)

    def judge(self, offset_ns: int | None) -> str:
        """The verdict on an offset from ``offset_ns`` (a caller with many frames asks for it once each)."""
        if offset_ns is None:
            return "clock_probation"
        return "clock_skew" if abs(offset_ns) > self.settings.max_offset_ns else "ok"

    def shift(self, offset_ns: int | None, t_ns: int) -> int:
        """``t_ns`` corrected by an offset from ``offset_ns`` (unchanged within the deadband)."""
        if offset_ns is None or abs(offset_ns) <= self.settings.deadband_ns:
            return t_ns
        return t_ns - offset_ns

    def forget(self, sensor_id: str) -> None:
        s = self._sensors.pop(sensor_id, None)
        if s is not None:
            self._withdraw(s)

    def report_ms(self) -> dict[str, float]:
        """Every measured sensor's offset in ms (positive: ahead), for the status reply."""
        offsets = {sensor_id: self._offset(s) for sensor_id, s in sorted(self._sensors.items())}
        return {sensor_id: round(o / MS, 1) for sensor_id, o in offsets.items() if o is not None}

    def __len__(self) -> int:
        return len(self._sensors)
