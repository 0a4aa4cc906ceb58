"""Grouping DOA frames of different sensors that belong to one acoustic instant.

A group opens at the earliest pending frame time ``t0`` and takes, per sensor, the first frame with
``t0 <= t < t0 + window``. The window allows for sound's travel across the site (343 m/s) plus capture
jitter. Groups close by message time, so the same messages give the same groups whatever the order and
moment they arrive in (each sensor's own frames arrive in order, as zenoh delivers one publisher's):

* ``complete``: every live sensor has a frame in the group or has sent one at or after its end, the
  pose of every member is settled (see ``PoseHistory.settled``), and at least ``min_members`` sensors
  are in it — the usual case, with no waiting (not during the first ``latency`` of message time, while
  every sensor is still new and unknown);
* ``watermark``: the newest DOA time seen is ``latency`` past the group's end, so a lagging or silent
  sensor holds nobody up (its frame, if it still comes, is late), and every member's pose is settled or
  the watermark is ``pose_wait`` further still: a pose stream a little behind the DOAs (a DOA delivered
  ahead of the pose sent before it: separate publishers, a replay) changes no estimate, while a robot
  whose poses stopped holds its groups by ``pose_wait`` at most;
* ``timeout``: only when the caller is idle (it passes ``now_ns``), ``timeout`` of wall time beyond
  window and latency has passed since the group's first frame arrived — the last group before a silence.

A sensor is live while its latest frame is within ``sensor_timeout`` of the newest DOA time and it has not
been declared gone (its liveliness token vanished). A frame older than a closed group's end is late.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from doanet.common.messages import DoaFrame

SPEED_OF_SOUND_M_S = 343.0


def window_for_site(site_extent_m: float, jitter_s: float) -> float:
    """Grouping window (s) for sensors up to ``site_extent_m`` apart and the given capture jitter."""
    return site_extent_m / SPEED_OF_SOUND_M_S + jitter_s


@dataclass(frozen=True)
class Group:
    """Frames of one instant, one per sensor, ordered by sensor id; arrival times are wall-clock ns."""

    t0_ns: int
    frames: tuple[DoaFrame, ...]
    last_arrival_ns: int
    closed_by: str


class _Pending(NamedTuple):
    """A queued frame; tuples order as the queue does (time, then sensor: unique among queued frames)."""

    t_ns: int
    sensor_id: str
    seq: int
    arrival_ns: int
    frame: DoaFrame


class Grouper:
    """Collects frames and releases complete groups; each frame is used at most once. Times in ns."""

    def __init__(self, window_ns: int, latency_ns: int, timeout_ns: int = 300_000_000,
                 sensor_timeout_ns: int = 2_000_000_000, settled: Callable[[str, int], bool] | None = None,
                 min_members: int = 2, pose_wait_ns: int = 200_000_000) -> None:
        self.window_ns = window_ns
        self.pose_wait_ns = pose_wait_ns
        self.min_members = min_members
        self.latency_ns = latency_ns
        self.timeout_ns = timeout_ns
        self.sensor_timeout_ns = sensor_timeout_ns
        self._settled = settled or (lambda sensor_id, t_ns: True)
        self._pending: list[_Pending] = []
        self._keys: set[tuple[str, int]] = set()
        self._last_t: dict[str, int] = {}
        self._by_last: list[tuple[int, str]] = []  # (last frame time, sensor) of every sensor, sorted
        self._gone: set[str] = set()
        self._closed_until_ns: int | None = None
        self.watermark_ns: int | None = None
        self._first_t_ns: int | None = None
        self._first_arrival_ns: int | None = None  # the earliest arrival of any queued frame

    def add(self, frame: DoaFrame, arrival_ns: int = 0) -> str:
        """Queue a frame: "ok", or "late" (its window is closed) or "duplicate" (same sensor and time queued)."""
        sensor_id, t_ns = frame.sensor_id, frame.t_ns
        self._note_last(sensor_id, t_ns)
        self._gone.discard(sensor_id)
        if self.watermark_ns is None or t_ns > self.watermark_ns:
            self.watermark_ns = t_ns
        if self._first_t_ns is None or t_ns < self._first_t_ns:
            self._first_t_ns = t_ns
        if self._closed_until_ns is not None and t_ns < self._closed_until_ns:
            return "late"
        key = (sensor_id, t_ns)
        if key in self._keys:
            return "duplicate"
        self._keys.add(key)
        pending = _Pending(t_ns, sensor_id, frame.seq, arrival_ns, frame)
        if self._first_arrival_ns is None or arrival_ns < self._first_arrival_ns:
            self._first_arrival_ns = arrival_ns
        if not self._pending or self._pending[-1] <= pending:
            self._pending.append(pending)  # frames mostly come in time order: no search
        else:
            bisect.insort(self._pending, pending)
        return "ok"

    def sensor_gone(self, sensor_id: str) -> None:
        """The sensor's liveliness vanished: stop waiting for it (a new frame makes it live again)."""
        if sensor_id in self._last_t:  # a departure of an id never seen keeps no state
            self._gone.add(sensor_id)

    def forget(self, sensor_id: str) -> None:
        """Drop the sensor's watermark and departure (it expired); its queued frames stay pending."""
        last = self._last_t.pop(sensor_id, None)
        if last is not None:
            del self._by_last[bisect.bisect_left(self._by_last, (last, sensor_id))]
        self._gone.discard(sensor_id)

    def _note_last(self, sensor_id: str, t_ns: int) -> None:
        last = self._last_t.get(sensor_id)
        if last is not None and last >= t_ns:
            return
        if last is not None:
            del self._by_last[bisect.bisect_left(self._by_last, (last, sensor_id))]
        self._last_t[sensor_id] = t_ns
        bisect.insort(self._by_last, (t_ns, sensor_id))

    def _live_start(self) -> int:
        """Index in the sorted last times of the first sensor heard within ``sensor_timeout`` of the watermark."""
        assert self.watermark_ns is not None
        return bisect.bisect_left(self._by_last, (self.watermark_ns - self.sensor_timeout_ns, ""))

    def _someone_behind(self, t_ns: int) -> bool:
        """Whether a live sensor has sent nothing at or after ``t_ns``: such a sensor is in no group that
        starts at ``t_ns`` and holds it open. A lookup in the sorted last times, not a pass over every sensor
        (the service asks after every batch of input, hundreds of times a second)."""
        lo = self._live_start()
        hi = bisect.bisect_left(self._by_last, (t_ns, ""))
        if not self._gone:  # the usual case: no departures, nothing to skip (and no slice of hundreds)
            return hi > lo
        return any(self._by_last[i][1] not in self._gone for i in range(lo, hi))

    def known_sensors(self) -> int:
        return len(self._last_t)

    def live_sensors(self) -> list[str]:
        if self.watermark_ns is None:
            return []
        horizon = self.watermark_ns - self.sensor_timeout_ns
        return sorted(s for s, t in self._last_t.items() if s not in self._gone and t >= horizon)

    def live_count(self) -> int:
        """``len(live_sensors())`` without listing them: the fusion asks at every scan."""
        if self.watermark_ns is None:
            return 0
        lo = self._live_start()
        gone = sum(1 for s in self._gone if self._last_t[s] >= self.watermark_ns - self.sensor_timeout_ns)
        return len(self._by_last) - lo - gone

    def pop_ready(self, now_ns: int | None = None) -> list[Group]:
        """Every group ready to close, oldest first; ``now_ns`` (wall clock) only when the caller is idle."""
        groups = []
        while self._pending:
            t0 = self._pending[0].t_ns
            assert self.watermark_ns is not None
            if (self.watermark_ns < t0 + self.window_ns + self.latency_ns and not self._may_time_out(now_ns)
                    and self._someone_behind(t0)):
                break  # neither watermark, complete nor timeout, without building the group
            members, end = self._members()
            reason = self._ready(members, end, now_ns)
            if not reason:
                break
            groups.append(self._close(members, end, reason))
        return groups

    def _may_time_out(self, now_ns: int | None) -> bool:
        """Whether the head group's idle timeout may have passed: its first frame arrived no earlier than any
        queued frame did, so before that frame's deadline it has not (the service polls with the clock
        whenever its inbox ran dry, after every sample or two while a block trickles in)."""
        if now_ns is None or self._first_arrival_ns is None:
            return now_ns is not None
        return now_ns >= self._first_arrival_ns + self.window_ns + self.latency_ns + self.timeout_ns

    def flush(self) -> list[Group]:
        """Close every pending group now (end of a replay or shutdown)."""
        groups = []
        while self._pending:
            members, end = self._members()
            groups.append(self._close(members, end, "flush"))
        return groups

    def _members(self) -> tuple[list[int], int]:
        end = self._pending[0].t_ns + self.window_ns
        members, seen = [], set()
        for i, p in enumerate(self._pending):
            if p.t_ns >= end:
                break
            if p.sensor_id not in seen:
                seen.add(p.sensor_id)
                members.append(i)
        return members, end

    def _ready(self, members: list[int], end: int, now_ns: int | None) -> str:
        frames = [self._pending[i].frame for i in members]
        assert self.watermark_ns is not None
        if self.watermark_ns >= end + self.latency_ns and (
                self.watermark_ns >= end + self.latency_ns + self.pose_wait_ns
                or all(self._settled(f.sensor_id, f.t_ns) for f in frames)):
            return "watermark"
        if self._complete(frames, end):
            return "complete"
        first_arrival = min(self._pending[i].arrival_ns for i in members)
        if now_ns is not None and now_ns >= first_arrival + self.window_ns + self.latency_ns + self.timeout_ns:
            return "timeout"
        return ""

    def _complete(self, frames: list[DoaFrame], end: int) -> bool:
        inside = {f.sensor_id for f in frames}
        assert self._first_t_ns is not None
        if len(inside) < self.min_members or frames[0].t_ns < self._first_t_ns + self.latency_ns:
            return False  # at start-up every sensor is new: let the watermark gather them first
        waiting = any(s not in inside for s in self._behind(end))
        return not waiting and all(self._settled(f.sensor_id, f.t_ns) for f in frames)

    def _behind(self, t_ns: int) -> list[str]:
        """Live sensors whose latest frame is older than ``t_ns`` (a slice of the sorted last times, not a
        pass over every sensor)."""
        lo = self._live_start()
        hi = bisect.bisect_left(self._by_last, (t_ns, ""))
        return [sensor_id for _, sensor_id in self._by_last[lo:hi] if sensor_id not in self._gone]

    def _close(self, members: list[int], end: int, reason: str) -> Group:
        chosen = [self._pending[i] for i in members]
        taken = set(members)
        self._pending = [p for i, p in enumerate(self._pending) if i not in taken]
        self._first_arrival_ns = min((p.arrival_ns for p in self._pending), default=None)
        for p in chosen:
            self._keys.discard((p.sensor_id, p.t_ns))
        self._closed_until_ns = end if self._closed_until_ns is None else max(self._closed_until_ns, end)
        frames = tuple(sorted((p.frame for p in chosen), key=lambda f: f.sensor_id))
        return Group(chosen[0].t_ns, frames, max(p.arrival_ns for p in chosen), reason)

    def __len__(self) -> int:
        return len(self._pending)
