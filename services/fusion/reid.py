"""Re-identification: a track confirmed where a track just lost could have walked keeps the lost one's id.

Issue 11's ``two_sources`` demo (``benchmarks/demo_audio`` seed 0, traced): at start-up the walker's track
sits where the rover's bearing of the radio crosses the walker's near-degenerate kinect-e / kinect-s line;
when the rover walks, that crossing slides and the track follows it out of the room at 2.6 m/s, is
deleted as too fast, and the walker is born again 0.3 s later under a new id. The source never went away;
its track did. Track-segment stitching gives the new track the old id when

* the old track is gone (deleted, not merged into a live one) for at most ``window_ns``;
* the new track's position at its confirmation is within reach of a point of the old track's *trail*
  (where it was seen in its last ``trail_ns``): 3 sigma of that point's position plus ``walk_m_s`` times
  the time since. A track that ran off along a sliding crossing was right, if ever, before it ran: every
  point of the trail is a place its source may have been;
* no live confirmed track is nearer to that point than the new track (it, not the newcomer, is the old
  track's source there; two crossing people keep their own tracks, so neither is ever lost).

The nearest such lost track (distance over reach) wins; each lost id is handed out once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from doanet.services.fusion.observations import FloatArray


@dataclass(frozen=True)
class Steady:
    """Where a track was seen: position (d,) m, position covariance (d, d) m^2, time ns."""

    position_m: FloatArray
    covariance_m2: FloatArray
    t_ns: int


@dataclass(frozen=True)
class Lost:
    """A deleted confirmed track: its id, where it was seen in its last ``trail_ns``, when it was deleted."""

    track_id: int
    trail: tuple[Steady, ...]
    lost_ns: int


@dataclass
class Reidentifier:
    """Lost confirmed tracks of the last ``window_ns``, and who may inherit their ids."""

    window_ns: int = 2_000_000_000
    walk_m_s: float = 1.0
    trail_ns: int = 3_000_000_000
    lost: list[Lost] = field(default_factory=list)

    def extend(self, trail: list[Steady], point: Steady) -> list[Steady]:
        """``trail`` with ``point`` added and the points older than ``trail_ns`` before it dropped."""
        return [p for p in trail if point.t_ns - p.t_ns <= self.trail_ns] + [point]

    def lose(self, track_id: int, trail: list[Steady], t_ns: int) -> None:
        """A confirmed track ``track_id`` was deleted at ``t_ns``; ``trail`` is where it was seen lately."""
        if track_id and trail:
            self.lost.append(Lost(track_id, tuple(trail), t_ns))

    def inherit(self, position_m: FloatArray, t_ns: int, live_m: FloatArray) -> int:
        """The lost id a track confirmed at ``position_m`` (d,) and ``t_ns`` inherits, or 0.

        live_m : (L, d) positions of the live confirmed tracks (the newcomer not among them).
        """
        best = self._heir_of(position_m, t_ns, live_m)
        if best is None:
            return 0
        self.lost.remove(best)
        return best.track_id

    def near_lost(self, position_m: FloatArray, t_ns: int, live_m: FloatArray) -> bool:
        """Whether ``position_m`` (d,) is where a lost track was seen: within 3 sigma of a point of its trail
        plus ``walk_m_s`` times the time since it was lost (not since that point: a newcomer anywhere a
        person could have walked since is an heir, but only one this near is the same source's return)."""
        return self._heir_of(position_m, t_ns, live_m, since_lost=True) is not None

    def _heir_of(self, position_m: FloatArray, t_ns: int, live_m: FloatArray, since_lost: bool = False) -> \
            Lost | None:
        self.lost = [g for g in self.lost if t_ns - g.lost_ns <= self.window_ns]
        best, best_ratio = None, 1.0
        for g in self.lost:
            ratio = min((self._ratio(p, position_m, t_ns - (g.lost_ns - p.t_ns if since_lost else 0), live_m)
                         for p in g.trail), default=np.inf)
            if ratio <= best_ratio:
                best, best_ratio = g, ratio
        return best

    def _ratio(self, point: Steady, position_m: FloatArray, t_ns: int, live_m: FloatArray) -> float:
        """Distance from ``point`` to the newcomer over its reach; inf where a live track is nearer."""
        sigma = float(np.sqrt(max(float(np.linalg.eigvalsh(point.covariance_m2).max()), 0.0)))
        reach = 3.0 * sigma + self.walk_m_s * max(0, t_ns - point.t_ns) / 1e9
        dist = float(np.linalg.norm(position_m - point.position_m))
        if len(live_m) and float(np.min(np.linalg.norm(live_m - point.position_m, axis=1))) < dist:
            return float(np.inf)
        return dist / reach if reach > 0 else float(np.inf)
