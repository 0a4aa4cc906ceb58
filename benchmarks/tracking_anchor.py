"""The anchor of ``benchmarks/tracking.py``: Stone Soup (benchmark-only dependency, ``pip install -e '.[bench]'``).

Per track an unscented Kalman filter on a constant-velocity state, updated in bearing space: each sensor's
detections carry that sensor's bearing measurement model at its pose of the scan (``Cartesian2DToBearing``,
or ``CartesianToElevationBearing`` in 3-D), and the sensors of a scan are processed one after the other.
Association per sensor: JPDA with exact marginals (``JPDAwithEHM``, told Pd and the clutter density) or
GNN (``GNNWith2DAssignment`` on the Mahalanobis distance). Births: bearings no track gated are triangulated
(a point needs bearings of at least ``birth_sensors`` sensors within 3 sigma), kept off live tracks, and a
tentative track is confirmed after ``confirm_scans`` consecutive scans in which at least ``birth_sensors``
sensors detected it. A track that nothing detected for ``miss_scans`` scans is deleted. One ``step`` call
per scan does all of it in-process; the benchmark times that call.
"""

from __future__ import annotations

import datetime
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from benchmarks.tracking_scenes import CLUTTER_EL_RAD, SensorScan
from doanet.common.geometry import unit_vector

try:
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.dataassociator.probability import JPDAwithEHM
    from stonesoup.functions import gm_reduce_single
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.hypothesiser.probability import PDAHypothesiser
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.measurement.nonlinear import Cartesian2DToBearing, CartesianToElevationBearing
    from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel, ConstantVelocity
    from stonesoup.predictor.kalman import UnscentedKalmanPredictor
    from stonesoup.types.angle import Bearing, Elevation
    from stonesoup.types.array import StateVector, StateVectors
    from stonesoup.types.detection import Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.types.track import Track
    from stonesoup.types.update import GaussianStateUpdate
    from stonesoup.updater.kalman import UnscentedKalmanUpdater
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise SystemExit("the tracking benchmark's anchor needs Stone Soup: pip install -e '.[bench]'") from exc

FloatArray = NDArray[np.float64]
EPOCH = datetime.datetime(2026, 1, 1)


@dataclass(frozen=True)
class AnchorSettings:
    """Stone Soup configuration; ``q`` is the CV model's noise diffusion coefficient (m^2/s^3)."""

    association: str = "jpda"
    q: float = 0.2
    pd: float = 0.9
    clutter: float = 0.5
    sigma_rad: float = float(np.radians(3.0))
    dims: int = 2
    prob_gate: float = 0.99
    gnn_missed_distance: float = 3.0
    birth_sensors: int = 3
    confirm_scans: int = 3
    miss_scans: int = 10
    birth_exclusion_m: float = 1.0
    birth_pos_sigma_m: float = 0.3
    birth_speed_sigma_m_s: float = 1.0


@dataclass
class _Life:
    track: Track
    born: int
    hits: int = 1
    misses: int = 0
    track_id: int = 0


class StoneSoupTracker:
    """Push one scan of every sensor's detections in, get the confirmed tracks' positions out."""

    def __init__(self, s: AnchorSettings) -> None:
        self.s = s
        d = s.dims
        self.mapping = (0, 2, 4)[:d]
        self.predictor = UnscentedKalmanPredictor(
            CombinedLinearGaussianTransitionModel([ConstantVelocity(s.q) for _ in range(d)]))
        self.updater = UnscentedKalmanUpdater(None)
        volume = 2 * np.pi * (1.0 if d == 2 else CLUTTER_EL_RAD[1] - CLUTTER_EL_RAD[0])
        if s.association == "jpda":
            hyp = PDAHypothesiser(self.predictor, self.updater, clutter_spatial_density=max(s.clutter, 0.01) / volume,
                                  prob_detect=s.pd, prob_gate=s.prob_gate)
            self.associator: Any = JPDAwithEHM(hyp)
        else:
            hyp = DistanceHypothesiser(self.predictor, self.updater, Mahalanobis(), s.gnn_missed_distance)
            self.associator = GNNWith2DAssignment(hyp)
        self.lives: list[_Life] = []
        self._next_id = 1
        self._scan = 0
        self._models: dict[tuple[str, tuple[float, ...]], Any] = {}

    def step(self, t_s: float, scans: tuple[SensorScan, ...]) -> tuple[list[int], FloatArray]:
        """Process one scan (every sensor at ``t_s``); returns confirmed track ids and positions (m, d)."""
        stamp = EPOCH + datetime.timedelta(seconds=t_s)
        detected = {id(life.track): 0 for life in self.lives}
        unclaimed: list[tuple[SensorScan, int]] = []
        for scan in scans:
            dets = self._detections(scan, stamp)
            claimed = self._update(dets, stamp, detected) if self.lives else set()
            unclaimed += [(scan, j) for j, det in enumerate(dets) if id(det) not in claimed]
        self._bookkeep(detected)
        self._births(unclaimed, stamp)
        self._scan += 1
        live = [life for life in self.lives if life.track_id]
        pos = np.array([[life.track.state_vector[i, 0] for i in self.mapping] for life in live])
        pos = pos.reshape(-1, self.s.dims)
        return [life.track_id for life in live], pos

    def _detections(self, scan: SensorScan, stamp: datetime.datetime) -> list[Detection]:
        model = self._model(scan)
        if self.s.dims == 2:
            return [Detection(StateVector([Bearing(a)]), timestamp=stamp, measurement_model=model)
                    for a in scan.world_azimuth_rad]
        assert scan.elevation_rad is not None
        return [Detection(StateVector([Elevation(e), Bearing(a)]), timestamp=stamp, measurement_model=model)
                for a, e in zip(scan.world_azimuth_rad, scan.elevation_rad, strict=True)]

    def _model(self, scan: SensorScan) -> Any:
        key = (scan.sensor_id, tuple(float(v) for v in scan.position_m))
        model = self._models.get(key)
        if model is None:
            var = self.s.sigma_rad**2
            if self.s.dims == 2:
                model = Cartesian2DToBearing(4, self.mapping, np.array([[var]]),
                                             translation_offset=StateVector(scan.position_m[:2]))
            else:
                model = CartesianToElevationBearing(6, self.mapping, np.diag([var, var]),
                                                    translation_offset=StateVector(scan.position_m))
            if len(self._models) > 10_000:
                self._models.clear()
            self._models[key] = model
        return model

    def _update(self, dets: list[Detection], stamp: datetime.datetime, detected: dict[int, int]) -> set[int]:
        """Associate one sensor's detections and update every track; returns ids of the gated detections."""
        tracks = {life.track for life in self.lives}
        hypotheses = self.associator.associate(tracks, set(dets), stamp)
        claimed: set[int] = set()
        for track, hyp in hypotheses.items():
            if self.s.association == "jpda":
                p_det = self._jpda_update(track, hyp, claimed)
            else:
                p_det = 1.0 if hyp else 0.0
                track.append(self.updater.update(hyp) if hyp else hyp.prediction)
                if hyp:
                    claimed.add(id(hyp.measurement))
            detected[id(track)] += p_det > 0.5
        if self.s.association != "jpda":
            claimed |= self._gated(tracks, dets, stamp)
        return claimed

    def _jpda_update(self, track: Track, multi: Any, claimed: set[int]) -> float:
        states, weights = [], []
        p_miss = 0.0
        for hyp in multi:
            if not hyp:
                states.append(hyp.prediction)
                p_miss = float(hyp.probability)
            else:
                states.append(self.updater.update(hyp))
                if float(hyp.probability) > 0.01:
                    claimed.add(id(hyp.measurement))
            weights.append(float(hyp.probability))
        means = StateVectors([s.state_vector for s in states])
        covars = np.stack([s.covar for s in states], axis=2)
        mean, covar = gm_reduce_single(means, covars, np.asarray(weights))
        track.append(GaussianStateUpdate(mean, covar, multi, multi[0].measurement.timestamp))
        return 1.0 - p_miss

    def _gated(self, tracks: set[Track], dets: list[Detection], stamp: datetime.datetime) -> set[int]:
        """GNN: detections inside any track's gate are not birth material either (3-sigma Mahalanobis)."""
        out: set[int] = set()
        for track in tracks:
            for hyp in self.associator.hypothesiser.hypothesise(track, set(dets), stamp):
                if hyp:
                    out.add(id(hyp.measurement))
        return out

    def _bookkeep(self, detected: dict[int, int]) -> None:
        keep = []
        for life in self.lives:
            hit = detected.get(id(life.track), 0) >= self.s.birth_sensors
            if not life.track_id:
                if not hit and self._scan > life.born:
                    continue
                life.hits += hit and self._scan > life.born
                if life.hits >= self.s.confirm_scans:
                    life.track_id, self._next_id = self._next_id, self._next_id + 1
            else:
                life.misses = 0 if detected.get(id(life.track), 0) >= 2 else life.misses + 1
                if life.misses >= self.s.miss_scans:
                    continue
            keep.append(life)
        self.lives = keep

    def _births(self, unclaimed: list[tuple[SensorScan, int]], stamp: datetime.datetime) -> None:
        live = np.array([[life.track.state_vector[i, 0] for i in self.mapping] for life in self.lives])
        for point in triangulate(unclaimed, self.s.dims, self.s.sigma_rad, self.s.birth_sensors):
            if len(live) and np.min(np.linalg.norm(live - point, axis=1)) < self.s.birth_exclusion_m:
                continue
            self.lives.append(_Life(Track([self._prior(point, stamp)]), self._scan))

    def _prior(self, point: FloatArray, stamp: datetime.datetime) -> GaussianState:
        d = self.s.dims
        mean = np.zeros(2 * d)
        mean[list(self.mapping)] = point
        var = np.tile([self.s.birth_pos_sigma_m**2, self.s.birth_speed_sigma_m_s**2], d)
        return GaussianState(StateVector(mean), np.diag(var), timestamp=stamp)


def _rays(unclaimed: list[tuple[SensorScan, int]], dims: int) -> tuple[FloatArray, FloatArray, list[str]]:
    origins, dirs, who = [], [], []
    for scan, j in unclaimed:
        az = scan.world_azimuth_rad[j]
        el = 0.0 if scan.elevation_rad is None else scan.elevation_rad[j]
        origins.append(scan.position_m[:dims])
        dirs.append(np.array(unit_vector(float(az), float(el)))[:dims])
        who.append(scan.sensor_id)
    return np.array(origins).reshape(-1, dims), np.array(dirs).reshape(-1, dims), who


def triangulate(unclaimed: list[tuple[SensorScan, int]], dims: int, sigma_rad: float,
                min_sensors: int) -> list[FloatArray]:
    """Greedy multi-source triangulation: points (d,) supported by bearings of >= ``min_sensors`` sensors.

    Candidates are the closest points of every pair of rays of two sensors; a sensor supports a point when one
    of its rays points within 3 sigma of it. The best-supported candidate (then least squared residual) is
    refined by linear least squares over its rays, its rays are removed, and the search repeats.
    """
    origins, dirs, who = _rays(unclaimed, dims)
    alive = np.ones(len(who), dtype=bool)
    out: list[FloatArray] = []
    while alive.sum() >= min_sensors:
        best = _best_candidate(origins, dirs, who, alive, sigma_rad, min_sensors)
        if best is None:
            break
        rays = best
        out.append(_least_squares(origins[rays], dirs[rays]))
        alive[rays] = False
    return out


def _best_candidate(origins: FloatArray, dirs: FloatArray, who: list[str], alive: NDArray[np.bool_],
                    sigma_rad: float, min_sensors: int) -> list[int] | None:
    idx = np.flatnonzero(alive)
    best: tuple[int, float, list[int]] | None = None
    for a, b in itertools.combinations(idx, 2):
        if who[a] == who[b]:
            continue
        point = _least_squares(origins[[a, b]], dirs[[a, b]])
        support, cost = _support(point, origins, dirs, who, idx, sigma_rad)
        if len(support) >= min_sensors and (best is None or (len(support), -cost) > (best[0], -best[1])):
            best = (len(support), cost, support)
    return None if best is None else best[2]


def _support(point: FloatArray, origins: FloatArray, dirs: FloatArray, who: list[str], idx: NDArray[np.intp],
             sigma_rad: float) -> tuple[list[int], float]:
    rel = point - origins[idx]
    dist = np.linalg.norm(rel, axis=1)
    cos = np.einsum("ij,ij->i", rel, dirs[idx]) / np.maximum(dist, 1e-9)
    err = np.arccos(np.clip(cos, -1.0, 1.0)) / sigma_rad
    chosen: dict[str, tuple[float, int]] = {}
    for e, i in zip(err, idx, strict=True):
        if e <= 3.0 and (who[i] not in chosen or e < chosen[who[i]][0]):
            chosen[who[i]] = (float(e), int(i))
    return [i for _, i in chosen.values()], float(sum(e * e for e, _ in chosen.values()))


def _least_squares(origins: FloatArray, dirs: FloatArray) -> FloatArray:
    """The point nearest (in squared perpendicular distance) to every ray."""
    d = origins.shape[1]
    proj = np.eye(d)[None] - dirs[:, :, None] * dirs[:, None, :]
    a = proj.sum(axis=0)
    b = np.einsum("kij,kj->i", proj, origins)
    return np.asarray(np.linalg.lstsq(a, b, rcond=None)[0], dtype=float)
