"""Tracking source positions over time: a constant-velocity Kalman filter per source, in the world frame.

Driven by pushing data in: ``step(t_ns, measurements)`` predicts every track to ``t_ns``, assigns the
measurements (positions with their Cramér–Rao covariance) to tracks by gated Mahalanobis distance
(optimal assignment), updates the assigned tracks, starts a tentative track for every measurement left
over (birth), gives a tentative track its ``track_id`` after ``confirm_hits`` hits (confirmation), and
drops tracks not updated for a while (deletion). Ids count up from 1 in confirmation order, so the same
measurements give the same ids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from doanet.services.fusion.observations import FloatArray

NOT_ASSIGNED = 1e12


@dataclass(frozen=True)
class TrackerSettings:
    """Filter and life-cycle parameters (times in ns).

    accel_sigma_m_s2 : white-noise acceleration of a source (how fast it may change velocity), m/s^2.
    speed_sigma_m_s : velocity uncertainty of a newborn track, m/s.
    measurement_floor_m : added in quadrature to each measurement's CRB sigma (what the bound does not model).
    gate_probability : chi-square gate on the innovation; a measurement outside it starts a new track...
    birth_exclusion_m : ...unless it lies this close to a confirmed track, whose outlier it then is (two
        sources closer than this share one track).
    birth_min_sensors : sensors a measurement needs to start a track; two rays always cross somewhere, so
        with several sources a two-sensor estimate may be a ghost (thesis Figure 4.7); it can still update.
    """

    dims: int = 2
    accel_sigma_m_s2: float = 0.2
    speed_sigma_m_s: float = 1.0
    measurement_floor_m: float = 0.1
    gate_probability: float = 0.999
    birth_exclusion_m: float = 0.5
    birth_min_sensors: int = 3
    confirm_hits: int = 3
    tentative_timeout_ns: int = 500_000_000
    delete_after_ns: int = 2_000_000_000


@dataclass(frozen=True)
class Measurement:
    """A located source: world position (d,) in m, its covariance (d, d) in m^2, how many sensors saw it."""

    position_m: FloatArray
    covariance_m2: FloatArray
    n_sensors: int = 3


@dataclass
class Track:
    """State ``x`` = (position (d,), velocity (d,)) in m and m/s with covariance ``p``; ``track_id`` 0 if tentative."""

    x: FloatArray
    p: FloatArray
    t_ns: int
    last_hit_ns: int
    hits: int = 1
    track_id: int = 0

    @property
    def dims(self) -> int:
        return int(self.x.shape[0] // 2)

    @property
    def position_m(self) -> FloatArray:
        return self.x[: self.dims]

    @property
    def covariance_m2(self) -> FloatArray:
        return self.p[: self.dims, : self.dims]


class Tracker:
    """All tracks of one site."""

    def __init__(self, settings: TrackerSettings) -> None:
        self.settings = settings
        self.tracks: list[Track] = []
        self.confirmed = 0
        self.deleted = 0
        self._gate = float(chi2.ppf(settings.gate_probability, settings.dims))

    def predicted(self, t_ns: int) -> list[FloatArray]:
        """Where every live track is expected at ``t_ns`` (no state change): priors for the association."""
        return [self._transition(t_ns - tr.t_ns)[0] @ tr.x for tr in self.tracks if not self._stale(tr, t_ns)]

    def step(self, t_ns: int, measurements: list[Measurement], birth_min_sensors: int | None = None,
             ) -> list[tuple[int, Track]]:
        """Process the measurements of one instant; (measurement index, track) of every confirmed update.

        ``birth_min_sensors`` overrides the setting (e.g. when fewer sensors than that are live at all).
        """
        need = self.settings.birth_min_sensors if birth_min_sensors is None else birth_min_sensors
        before = len(self.tracks)
        self.tracks = [tr for tr in self.tracks if not self._stale(tr, t_ns)]
        self.deleted += before - len(self.tracks)
        for tr in self.tracks:
            self._predict(tr, t_ns)
        pairs = self._assign(measurements)
        for m, k in pairs:
            self._update(self.tracks[k], measurements[m], t_ns)
        taken = {m for m, _ in pairs}
        born = [(m, self._birth(measurements[m], t_ns)) for m in range(len(measurements)) if m not in taken
                and measurements[m].n_sensors >= need and not self._near_confirmed(measurements[m])]
        self.tracks.extend(tr for _, tr in born)
        out = []
        for m, tr in [(m, self.tracks[k]) for m, k in pairs] + born:
            if not tr.track_id and tr.hits >= self.settings.confirm_hits:
                self.confirmed += 1
                tr.track_id = self.confirmed
            if tr.track_id:
                out.append((m, tr))
        return sorted(out, key=lambda pair: pair[1].track_id)

    def _near_confirmed(self, meas: Measurement) -> bool:
        d = self.settings.dims
        return any(float(np.linalg.norm(meas.position_m[:d] - tr.position_m)) < self.settings.birth_exclusion_m
                   for tr in self.tracks if tr.track_id)

    def _stale(self, tr: Track, t_ns: int) -> bool:
        limit = self.settings.delete_after_ns if tr.track_id else self.settings.tentative_timeout_ns
        return t_ns - tr.last_hit_ns > limit

    def _transition(self, dt_ns: int) -> tuple[FloatArray, FloatArray]:
        """Constant-velocity transition F and white-acceleration process noise Q over ``dt_ns``."""
        d = self.settings.dims
        dt = max(0, dt_ns) / 1e9
        f = np.eye(2 * d)
        f[:d, d:] = dt * np.eye(d)
        q1 = self.settings.accel_sigma_m_s2**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        return f, np.asarray(np.kron(q1, np.eye(d)), dtype=float)

    def _predict(self, tr: Track, t_ns: int) -> None:
        f, q = self._transition(t_ns - tr.t_ns)
        tr.x = f @ tr.x
        tr.p = f @ tr.p @ f.T + q
        tr.t_ns = max(tr.t_ns, t_ns)

    def _noise(self, meas: Measurement) -> FloatArray:
        d = self.settings.dims
        return np.asarray(meas.covariance_m2[:d, :d] + self.settings.measurement_floor_m**2 * np.eye(d), dtype=float)

    def _assign(self, measurements: list[Measurement]) -> list[tuple[int, int]]:
        """Confirmed tracks choose first, so a tentative duplicate cannot steal a source's measurements."""
        confirmed = [k for k, tr in enumerate(self.tracks) if tr.track_id]
        pairs = self._assign_to(measurements, list(range(len(measurements))), confirmed)
        taken = {m for m, _ in pairs}
        tentative = [k for k, tr in enumerate(self.tracks) if not tr.track_id]
        free = [m for m in range(len(measurements)) if m not in taken]
        return sorted(pairs + self._assign_to(measurements, free, tentative))

    def _assign_to(self, measurements: list[Measurement], rows: list[int], tracks: list[int]) -> list[tuple[int, int]]:
        """Optimal gated assignment of measurements ``rows`` to tracks ``tracks`` (indices into the lists)."""
        if not rows or not tracks:
            return []
        d = self.settings.dims
        cost = np.full((len(rows), len(tracks)), NOT_ASSIGNED)
        for i, m in enumerate(rows):
            r = self._noise(measurements[m])
            for j, k in enumerate(tracks):
                tr = self.tracks[k]
                nu = measurements[m].position_m[:d] - tr.position_m
                d2 = float(nu @ np.linalg.solve(tr.covariance_m2 + r, nu))
                if d2 <= self._gate:
                    cost[i, j] = d2
        picked = linear_sum_assignment(cost)
        return [(rows[i], tracks[j]) for i, j in zip(*picked, strict=True) if cost[i, j] < NOT_ASSIGNED]

    def _update(self, tr: Track, meas: Measurement, t_ns: int) -> None:
        d = self.settings.dims
        h = np.hstack([np.eye(d), np.zeros((d, d))])
        s = h @ tr.p @ h.T + self._noise(meas)
        gain = np.linalg.solve(s, h @ tr.p).T
        tr.x = tr.x + gain @ (meas.position_m[:d] - h @ tr.x)
        joseph = np.eye(2 * d) - gain @ h
        tr.p = joseph @ tr.p @ joseph.T + gain @ self._noise(meas) @ gain.T
        tr.hits += 1
        tr.last_hit_ns = t_ns

    def _birth(self, meas: Measurement, t_ns: int) -> Track:
        d = self.settings.dims
        p = np.zeros((2 * d, 2 * d))
        p[:d, :d] = self._noise(meas)
        p[d:, d:] = self.settings.speed_sigma_m_s**2 * np.eye(d)
        return Track(np.concatenate([meas.position_m[:d], np.zeros(d)]), p, t_ns, t_ns)
