"""Track-oriented fusion: predicted tracks claim bearings, are updated from them, and births fill the rest.

Driven by pushing data in: ``step(t_ns, bearings, need)`` takes one group's world bearings and

1. predicts every track to ``t_ns`` (constant velocity, white acceleration);
2. lets the tracks claim bearings (``claims``: per-sensor assignment with missed-detection and clutter
   costs; confirmed tracks first, then tentative ones);
3. updates each track from its bearings (``bearing_filter``: iterated EKF in bearing space), weighed by
   their JPDA probabilities, sensor after sensor (``sequential``);
4. locates births from the bearings nobody claimed (``births``), kept apart from live tracks in bearing space;
5. confirms a tentative track when ``confirm_hits`` of its last ``confirm_window`` scans saw it with at least
   ``need`` sensors, deletes a tentative track that can no longer make it, merges confirmed duplicates that
   stay statistically one for ``merge_scans`` scans, and deletes a confirmed track unseen (fewer than
   ``min_hit_sensors`` bearings) for ``delete_after_ns`` or grown wider than ``max_sigma_m``, or back from a
   pause on bearings that fit no one place (``jump_sigmas``: ended before births, which get its bearings).

Every confirmed track is reported every scan, ``coasting`` when it was not seen, so ids never flicker;
``held`` marks one whose position is not known (``contest``, ``drift``, ``hold_unseen_ns``), which the fusion
leaves out. Ids count up from 1 in confirmation order; the same input gives the same ids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2, norm

from doanet.services.fusion.association import AssociationSettings
from doanet.services.fusion.bearing_filter import iterated_update, transition
from doanet.services.fusion.bearing_model import predict_bearings
from doanet.services.fusion.births import Birth, find_births, unclaimed
from doanet.services.fusion.claims import ClaimModel, Claims, claim, measured_angles, scan_llr, sensor_arrays
from doanet.services.fusion.contest import Contest, contested_points, locates, misfit_sigmas, unseen_directions
from doanet.services.fusion.drift import Drift
from doanet.services.fusion.observations import Bearings, FloatArray
from doanet.services.fusion.reid import Reidentifier, Steady
from doanet.services.fusion.sequential import update_sequentially
from doanet.services.fusion.weights import combined, marginals, resplit_twins


@dataclass(frozen=True)
class TrackerSettings:
    """Filter, detection model and life-cycle parameters (times in ns).

    accel_sigma_m_s2 : white-noise acceleration of a source, m/s^2.
    speed_sigma_m_s : velocity uncertainty of a newborn track, m/s.
    measurement_floor_m : added in quadrature to a birth's CRB sigma.
    gate_probability : chi-square gate on a bearing's innovation.
    pd, clutter_per_rad : detection probability of a source per sensor and scan; false bearings per sensor
        per radian of azimuth (0.08: one every two scans over the full circle).
    birth_min_sensors : sensors a birth needs (fewer if fewer are live): two rays always cross somewhere.
    confirm_hits, confirm_window : M-of-N confirmation over scans.
    min_hit_sensors : bearings a confirmed track needs in a scan to count as seen (not coasting); a scan
        counts as seen only if its log-likelihood ratio (``claims.scan_llr``) favours a source too.
    drop_after_scans : a confirmed track unseen this many scans in a row while the sensors did hear
        something (at least ``need`` of them reported detections) is deleted: its source moved or stopped and
        another one speaks. Unseen in silence, it coasts for ``delete_after_ns``.
    coast_velocity_tau_s : while a track coasts its mean velocity relaxes to zero with this time constant
        (an Ornstein-Uhlenbeck velocity): a speaker who falls silent has most likely stopped, and a coasting
        prediction with the old velocity runs away from where they are. The covariance still grows as
        constant velocity has it, so the gate stays wide enough to take the speaker back.
    min_update_sensors : bearings a track needs in a scan to be updated from them: one bearing alone only
        says the direction, and a coasting track would slide along it towards the sensor.
    max_speed_m_s, speed_confidence : people walk, they do not run at 3 m/s: a track whose speed exceeds
        ``max_speed_m_s`` with probability ``speed_confidence`` (its speed sigma along its velocity) is deleted.
        Such tracks are crossings of different sources' bearings that slide as a robot moves (the audio
        demo's ghosts run off at 2.5-4 m/s), not people.
    reid_window_ns : a track confirmed within this long of a confirmed track's deletion, where that track
        could have walked since it last moved like a person, gets the lost track's id (``reid``); 0: never.
    sequential_max_sensors : groups of at most this many sensors update the tracks sensor after sensor
        (``sequential``: each sensor's bearings weighed against the tracks the sensors before it updated);
        larger groups in one joint update (cheaper: the sequential one costs sensors x tracks updates).
    mixture_update : in the sequential update, each sensor's PDA update is the mixture of every hypothesis'
        posterior (and the prior, "none is the track's") reduced to one Gaussian, as the JPDA filter has it,
        instead of one update from the probability-weighted mean bearing (``sequential``). Off: it helped
        three sources and hurt four on the tuning seeds (measured in ``sequential``'s docstring).
    mixture_covariance : without ``mixture_update``, the combined update's mean with the mixture's covariance
        about it: a track between two likely bearings stays as wide as they are far apart (``sequential``).
    encounter_m : a confirmed track within this distance of another confirmed track takes the mixture's mean
        too (``mixture_update`` for that track and scan): sources that close share their bearings, and the
        combined mean pulled both tracks to the middle and let them leave swapped (``sequential``); 0: never.
    jump_sigmas, jump_after_ns : a confirmed track unseen for ``jump_after_ns`` or more whose bearings, after
        its update, miss its new position by an rms of more than ``jump_sigmas`` bearing sigmas is ended
        (deleted at once, its bearings left to births): its source jumped (a speaker who went quiet and spoke
        again at the next spot) and the update from the old place dragged it somewhere neither place is. A
        track unseen for less is more likely to have taken a stray bearing; 0 sigmas: never.
    hold_unseen_ns : a confirmed track unseen this long is held (not published) in a scan with bearings in it:
        its prediction is no position the bearings gave, and while the sensors hear something that is not it,
        its source has most likely moved (the 3-D speaker's next spot). Through silence it is still published,
        coasting. 0: never.
    hold_contested : a confirmed track whose position rests on a bearing that another sensor's free bearing
        keeps crossing elsewhere is marked ``held`` (``contest``): the fusion does not publish it.
    hold_adrift : a track that moved more than ``drift.DRIFT_M`` along directions its bearings leave loose,
        since a scan last located it, is held until one does (``drift``).
    reacquire : a tentative track where a confirmed track was just lost (``reid.near_lost``) counts a scan whose
        bearings locate it with ``min_hit_sensors`` of them towards confirmation, as a confirmed track does.
    """

    dims: int = 2
    accel_sigma_m_s2: float = 0.5
    speed_sigma_m_s: float = 1.0
    measurement_floor_m: float = 0.1
    gate_probability: float = 0.999
    pd: float = 0.9
    clutter_per_rad: float = 0.08
    birth_min_sensors: int = 3
    confirm_hits: int = 3
    confirm_window: int = 4
    min_hit_sensors: int = 2
    delete_after_ns: int = 2_000_000_000
    max_sigma_m: float = 2.0
    merge_scans: int = 20
    drop_after_scans: int = 8
    min_update_sensors: int = 2
    iterations: int = 3
    max_speed_m_s: float = 2.0
    speed_confidence: float = 0.9
    coast_velocity_tau_s: float = 1.0
    sequential_max_sensors: int = 16
    reid_window_ns: int = 2_000_000_000
    mixture_update: bool = False
    mixture_covariance: bool = True
    encounter_m: float = 1.0
    hold_contested: bool = True
    hold_adrift: bool = True
    reacquire: bool = True
    jump_sigmas: float = 3.0
    jump_after_ns: int = 1_000_000_000
    hold_unseen_ns: int = 1_000_000_000

    @property
    def window(self) -> int:
        """Scans of the M-of-N confirmation (never fewer than ``confirm_hits``)."""
        return max(self.confirm_window, self.confirm_hits)

    @property
    def model(self) -> ClaimModel:
        return ClaimModel(self.dims, self.pd, self.clutter_per_rad, self.gate_probability)


@dataclass
class Track:
    """State ``x`` = (position (d,), velocity (d,)) in m and m/s, covariance ``p``; ``track_id`` 0 if tentative."""

    x: FloatArray
    p: FloatArray
    t_ns: int
    last_seen_ns: int
    height_m: float = 0.0
    track_id: int = 0
    seen: list[bool] = field(default_factory=list)
    rows: list[int] = field(default_factory=list)
    residual_rms_rad: float = 0.0
    twin_scans: int = 0
    unheard: int = 0
    trail: list[Steady] = field(default_factory=list)
    contest: Contest = field(default_factory=Contest)
    drift: Drift = field(default_factory=Drift)
    ended: bool = False
    stale: bool = False

    @property
    def dims(self) -> int:
        return int(self.x.shape[0] // 2)

    @property
    def position_m(self) -> FloatArray:
        return self.x[: self.dims]

    @property
    def covariance_m2(self) -> FloatArray:
        return self.p[: self.dims, : self.dims]

    @property
    def coasting(self) -> bool:
        return not (self.seen and self.seen[-1])

    @property
    def held(self) -> bool:
        """Whether its position is not known (``contest``, ``drift`` or ``stale``): the fusion does not publish it."""
        return self.contest.held or self.drift.held or self.stale


class Tracker:
    """All tracks of one site."""

    def __init__(self, settings: TrackerSettings, association: AssociationSettings | None = None) -> None:
        self.settings = settings
        self.association = association or AssociationSettings(settings.dims)
        self.tracks: list[Track] = []
        self.confirmed = 0
        self.deleted = 0
        self.merged = 0
        self._merge_gate = float(chi2.ppf(0.99, 2 * settings.dims))
        self._speed_z = float(norm.ppf(settings.speed_confidence))
        self._reid = Reidentifier(settings.reid_window_ns)
        self._last_id = 0

    def step(self, t_ns: int, bearings: Bearings, need: int | None = None) -> list[Track]:
        """Process one group's bearings; every confirmed track afterwards, by id (``rows``: what it claimed)."""
        need = self.settings.birth_min_sensors if need is None else need
        for tr in self.tracks:
            self._predict(tr, t_ns)
        claims = self._claim(bearings)
        heard = len(np.unique(bearings.obs)) >= need
        # Tracks that contest bearings, few sensors: sensor after sensor (``sequential``); a lone track, or
        # many sensors: one joint update (sequential costs sensors x tracks updates; a lone track has nobody
        # to tell its bearings from, and one source's CPU per scan doubled for the same OSPA).
        one_by_one = len(self.tracks) > 1 and len(bearings.observations) <= self.settings.sequential_max_sensors
        if one_by_one:
            update_sequentially(self.tracks, [len(r) >= self.settings.min_update_sensors for r in claims.rows],
                                bearings, self.settings.model, self.settings.iterations, self._mixed(),
                                self.settings.mixture_covariance)
        beta = marginals(bearings, claims.cost, claims.gated) if self.tracks and not one_by_one else None
        for k, (tr, rows) in enumerate(zip(self.tracks, claims.rows, strict=True)):
            llr = scan_llr(claims.worth[k, rows], len(bearings.observations), self.settings.model)
            returning = bool(tr.track_id) and t_ns - tr.last_seen_ns >= self.settings.jump_after_ns
            if one_by_one:
                tr.rows = sorted(rows)
            else:
                self._update(tr, bearings, rows, beta if beta is None else beta[k])
            tr.ended = returning and self._jumped(tr, bearings)
            if not tr.ended:
                self._life(tr, len(rows), t_ns, need, llr, heard, self._reacquired(tr, bearings, rows, t_ns))
            hold_ns = self.settings.hold_unseen_ns
            tr.stale = bool(hold_ns) and t_ns - tr.last_seen_ns >= hold_ns and len(bearings) > 0
        if self.settings.hold_contested:
            self._contest(bearings, claims.rows)
        if self.settings.hold_adrift:
            for tr, rows in zip(self.tracks, claims.rows, strict=True):
                if rows and not tr.ended:
                    tr.drift.update(tr.position_m, unseen_directions(bearings, sorted(rows), tr.position_m))
        for tr in self.tracks:
            if tr.seen and tr.seen[-1] and not tr.held and self.settings.reid_window_ns:
                tr.trail = self._reid.extend(tr.trail, Steady(tr.position_m.copy(), tr.covariance_m2.copy(), t_ns))
        kept = [rows for tr, rows in zip(self.tracks, claims.rows, strict=True) if not tr.ended]
        self._births(bearings, [r for rows in kept for r in rows], t_ns, need)
        self._prune(t_ns)
        return sorted((tr for tr in self.tracks if tr.track_id), key=lambda tr: tr.track_id)

    def _mixed(self) -> list[bool]:
        """Per track, whether its sequential update takes the PDA mixture's mean: every track with
        ``mixture_update``, else the confirmed tracks in an encounter (within ``encounter_m`` of another)."""
        if self.settings.mixture_update or not self.settings.encounter_m:
            return [self.settings.mixture_update] * len(self.tracks)
        confirmed = [tr for tr in self.tracks if tr.track_id]
        pos = self._confirmed_m()
        near = np.linalg.norm(pos[:, None] - pos[None], axis=-1) < self.settings.encounter_m
        met = {id(tr) for tr, row in zip(confirmed, near, strict=True) if row.sum() > 1}  # itself, and another
        return [id(tr) in met for tr in self.tracks]

    def _confirmed_m(self) -> FloatArray:
        """(L, d) positions of the confirmed tracks, in track order."""
        return np.array([tr.position_m for tr in self.tracks if tr.track_id]).reshape(-1, self.settings.dims)

    def _predict(self, tr: Track, t_ns: int) -> None:
        dt_s = (t_ns - tr.t_ns) / 1e9
        f, q = transition(self.settings.dims, dt_s, self.settings.accel_sigma_m_s2)
        # A coasting track's mean velocity relaxes to zero, but its covariance grows as constant velocity
        # would have it: the decay is a guess about the speaker, not information, and the wider gate is what
        # lets the track take the speaker's bearings again wherever they went.
        mean = _coast_transition(self.settings.dims, dt_s, self.settings.coast_velocity_tau_s) \
            if tr.coasting and tr.seen else f
        tr.x = mean @ tr.x
        tr.p = f @ tr.p @ f.T + q
        tr.t_ns = max(tr.t_ns, t_ns)

    def _claim(self, bearings: Bearings) -> Claims:
        d = self.settings.dims
        positions = np.array([tr.position_m for tr in self.tracks]).reshape(-1, d)
        covs = np.array([tr.covariance_m2 for tr in self.tracks]).reshape(-1, d, d)
        confirmed = [k for k, tr in enumerate(self.tracks) if tr.track_id]
        tentative = [k for k, tr in enumerate(self.tracks) if not tr.track_id]
        return claim(bearings, positions, covs, self.settings.model, [confirmed + tentative])

    def _update(self, tr: Track, bearings: Bearings, rows: list[int], beta: FloatArray | None) -> None:
        """From the track's bearings weighed by their association probabilities (or the claimed ones)."""
        tr.rows = sorted(rows)
        if len(rows) < self.settings.min_update_sensors:
            return
        sensors, sigma, pos_sigma = sensor_arrays(bearings)
        measured = measured_angles(bearings, tr.dims)
        if beta is None:
            obs, z, weight, spread = bearings.obs[tr.rows], measured[tr.rows], None, None
        else:
            predicted, _, _ = predict_bearings(tr.position_m[None, :], sensors)
            beta = resplit_twins(beta, bearings, measured, predicted[0], tr.x, tr.p, sensors, sigma, pos_sigma)
            obs, z, weight, spread = combined(beta, bearings, measured, predicted[0])
        if len(obs):
            tr.x, tr.p, res = iterated_update(tr.x, tr.p, z, sensors[obs], sigma[obs], pos_sigma[obs],
                                              self.settings.iterations, weight, spread)
            tr.residual_rms_rad = float(np.sqrt(np.mean(res**2)))
            tr.height_m = float(np.mean(sensors[obs, 2]))

    def _life(self, tr: Track, n_claimed: int, t_ns: int, need: int, llr: float, heard: bool,
              reacquired: bool = False) -> None:
        """Seen or not this scan; confirmation after ``confirm_hits`` of the last ``confirm_window`` scans."""
        vouched = bool(tr.track_id) or reacquired
        enough = min(need, self.settings.min_hit_sensors) if vouched else need
        tr.seen.append(n_claimed >= enough and llr > 0)
        tr.seen = tr.seen[-self.settings.window:]
        if tr.seen[-1]:
            tr.last_seen_ns = t_ns
        tr.unheard = 0 if tr.seen[-1] or not heard else tr.unheard + 1
        if not tr.track_id and sum(tr.seen) >= self.settings.confirm_hits:
            self.confirmed += 1
            inherited = self._reid.inherit(tr.position_m, t_ns, self._confirmed_m()) if self.settings.reid_window_ns \
                else 0
            if not inherited:
                self._last_id += 1
            tr.track_id = inherited or self._last_id

    def _reacquired(self, tr: Track, bearings: Bearings, rows: list[int], t_ns: int) -> bool:
        """Whether tentative ``tr``, located by this scan's bearings ``rows``, is where a confirmed track was just
        lost (``reid``): a source already tracked there, so its scans count as a confirmed track's do
        (``min_hit_sensors`` bearings). Not on a pair of bearings that leaves it loose: at start-up the
        walker's kinect-e / kinect-s pair, near-parallel, confirmed a track 1.4-2.3 m off (``--drop 0.3``)."""
        if tr.track_id or not self.settings.reacquire or not self.settings.reid_window_ns or not self._reid.lost:
            return False
        return self._reid.near_lost(tr.position_m, t_ns, self._confirmed_m()) and \
            locates(bearings, sorted(rows), tr.position_m)

    def _jumped(self, tr: Track, bearings: Bearings) -> bool:
        """Whether ``tr``'s claimed bearings miss its updated position by more than ``jump_sigmas`` (rms)."""
        if not self.settings.jump_sigmas or len(tr.rows) < self.settings.min_update_sensors:
            return False
        return misfit_sigmas(bearings, tr.rows, tr.position_m) > self.settings.jump_sigmas

    def _contest(self, bearings: Bearings, rows: list[list[int]]) -> None:
        """Each track that claimed bearings (tentative ones too, so that a track confirmed while contested is
        held from its first estimate): is its position contested by a bearing no confirmed track claimed?"""
        confirmed = [k for k, tr in enumerate(self.tracks) if tr.track_id and not tr.ended]
        free = {int(r) for r in unclaimed(bearings, [r for k in confirmed for r in rows[k]])}
        for tr, claimed in zip(self.tracks, rows, strict=True):
            if claimed and not tr.ended:
                others = sorted(free - set(claimed))
                tr.contest.update(contested_points(bearings, sorted(claimed), others, tr.position_m),
                                  locates(bearings, sorted(claimed), tr.position_m))

    def _births(self, bearings: Bearings, claimed_rows: list[int], t_ns: int, need: int) -> None:
        assoc = AssociationSettings(self.settings.dims, "ml", need, self.association.gate_sigma,
                                    self.association.max_sources, self.association.anchors, false_alarm=None,
                                    options=self.association.options)
        live = self.tracks
        births = find_births(bearings, claimed_rows, assoc, self.settings.model,
                             np.array([tr.position_m for tr in live]).reshape(-1, self.settings.dims),
                             np.array([tr.covariance_m2 for tr in live]).reshape(-1, *(2 * [self.settings.dims])))
        self.tracks.extend(self._born(b, bearings, t_ns) for b in births)

    def _born(self, birth: Birth, bearings: Bearings, t_ns: int) -> Track:
        d = self.settings.dims
        p = np.zeros((2 * d, 2 * d))
        p[:d, :d] = birth.covariance_m2[:d, :d] + self.settings.measurement_floor_m**2 * np.eye(d)
        p[d:, d:] = self.settings.speed_sigma_m_s**2 * np.eye(d)
        heights = [bearings.observations[int(bearings.obs[r])].position_m[2] for r in birth.rows]
        return Track(np.concatenate([birth.position_m[:d], np.zeros(d)]), p, t_ns, t_ns, float(np.mean(heights)),
                     seen=[True], rows=list(birth.rows))

    def _prune(self, t_ns: int) -> None:
        s = self.settings
        keep = []
        for tr in self.tracks:
            wide = float(np.sqrt(np.max(np.linalg.eigvalsh(tr.covariance_m2)))) > s.max_sigma_m
            dead = wide or tr.ended or self._too_fast(tr)
            if tr.track_id:
                dead = dead or t_ns - tr.last_seen_ns > s.delete_after_ns or tr.unheard >= s.drop_after_scans
            else:
                missing = s.window - len(tr.seen)
                dead = dead or sum(tr.seen) + missing < s.confirm_hits
            if dead:
                self.deleted += 1
                self._reid.lose(tr.track_id, tr.trail, t_ns)
            else:
                keep.append(tr)
        self.tracks = self._merge(keep)

    def _too_fast(self, tr: Track) -> bool:
        """Whether ``tr``'s speed exceeds ``max_speed_m_s`` with probability ``speed_confidence`` (Gaussian
        along the velocity's direction)."""
        d = tr.dims
        speed = float(np.linalg.norm(tr.x[d:]))
        if speed <= self.settings.max_speed_m_s:
            return False
        u = tr.x[d:] / speed
        sigma = math.sqrt(max(float(u @ tr.p[d:, d:] @ u), 0.0))
        return speed - self.settings.max_speed_m_s > self._speed_z * sigma

    def _merge(self, tracks: list[Track]) -> list[Track]:
        """Drop the younger of two confirmed tracks that have been one state (position and velocity) too long.

        Crossing sources are one position for a scan or two but not one velocity, so they are kept apart.
        """
        confirmed = [tr for tr in tracks if tr.track_id]
        young = {id(b if b.track_id > a.track_id else a)
                 for i, a in enumerate(confirmed) for b in confirmed[i + 1:] if self._twins(a, b)}
        for tr in confirmed:
            tr.twin_scans = tr.twin_scans + 1 if id(tr) in young else 0
        drop = {id(tr) for tr in confirmed if tr.twin_scans >= self.settings.merge_scans}
        self.merged += len(drop)
        self.deleted += len(drop)
        return [tr for tr in tracks if id(tr) not in drop]

    def _twins(self, a: Track, b: Track) -> bool:
        dx = a.x - b.x
        return float(dx @ np.linalg.solve(a.p + b.p, dx)) <= self._merge_gate


def _coast_transition(dims: int, dt_s: float, tau_s: float) -> FloatArray:
    """Transition (2d, 2d) of a coasting track: the velocity decays as ``exp(-dt / tau)`` and the position
    moves by its integral ``tau (1 - exp(-dt / tau)) v``."""
    a = math.exp(-max(0.0, dt_s) / tau_s)
    f = np.eye(2 * dims)
    f[:dims, dims:] = tau_s * (1 - a) * np.eye(dims)
    f[dims:, dims:] = a * np.eye(dims)
    return f
