"""Tracks claim bearings: per-sensor assignment with log-likelihood costs, missed detections and clutter.

Each bearing hypothesis is gated against each track's predicted bearing from that sensor's pose, with the
track's position covariance carried into bearing space (``S = H P H' + R``). Assigning track ``t`` to
detection ``j`` costs the negative log-likelihood ratio against "``t`` missed, ``j`` is clutter"::

    c = 0.5 nu' S^-1 nu + 0.5 log det(2 pi S) + log(lambda (1 - Pd) / Pd)

(``lambda`` the clutter density per radian, per steradian in 3-D), so only pairs with ``c < 0`` are worth
making, and a wide (coasting) track pays for its width through the log-determinant. The same costs give a
track's log-likelihood ratio for one scan (``scan_llr``): is it a source, or are its bearings clutter? Every sensor's
detections go to tracks by an optimal assignment, one detection per track and per sensor at most; the
hypotheses of one detection (a ``front_back`` or ``mirror`` pair) compete for one column, so at most one of
them is used. Sensors are assigned independently: a source's bearings at different sensors are independent
given the track, so the joint assignment factors per sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from doanet.services.fusion.bearing_model import bearing_noise, predict_bearings, residual
from doanet.services.fusion.observations import Bearings, FloatArray, IntArray


@dataclass(frozen=True)
class ClaimModel:
    """Detection and clutter model: ``pd`` per sensor and scan, ``clutter_per_rad`` false bearings per radian."""

    dims: int = 2
    pd: float = 0.9
    clutter_per_rad: float = 0.08
    gate_probability: float = 0.999

    @property
    def angles(self) -> int:
        return self.dims - 1

    @property
    def clutter_density(self) -> float:
        """Per radian in 2-D; in 3-D the same count of false bearings spread over the sphere (per steradian)."""
        return self.clutter_per_rad if self.dims == 2 else self.clutter_per_rad * 2 * math.pi / (4 * math.pi)

    @property
    def gate(self) -> float:
        return chi2_gate(self.gate_probability, self.angles)


@lru_cache(maxsize=1024)
def chi2_gate(probability: float, dof: int) -> float:
    """``chi2.ppf(probability, dof)``, remembered: scipy takes ~80 us a call, and the claims ask every scan
    (the sequential update once per sensor)."""
    return float(chi2.ppf(probability, dof))


def measured_angles(bearings: Bearings, dims: int) -> FloatArray:
    """(H, m) world azimuth (and elevation) of every hypothesis."""
    if dims == 2 or bearings.elevation_rad is None:
        return bearings.azimuth_rad[:, None]
    return np.stack([bearings.azimuth_rad, bearings.elevation_rad], axis=-1)


def sensor_arrays(bearings: Bearings) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(N, 3) positions, (N,) bearing sigmas and (N,) position sigmas of the group's observations (read-only)."""
    return bearings.sensors


def pair_costs(bearings: Bearings, positions_m: FloatArray, covariances_m2: FloatArray,
               model: ClaimModel) -> tuple[FloatArray, FloatArray]:
    """Assignment cost and normalised distance d2 of every (track, hypothesis) pair, both (T, H).

    positions_m : (T, d); covariances_m2 : (T, d, d) position covariances.
    """
    sensors, sigma, pos_sigma = sensor_arrays(bearings)
    z_hat, jac, rng = predict_bearings(positions_m, sensors)
    noise = bearing_noise(sigma, pos_sigma, rng)
    m = model.angles
    s = np.einsum("tnad,tde,tnbe->tnab", jac, covariances_m2, jac) + noise[..., None, None] * np.eye(m)
    rows = bearings.obs
    nu = residual(measured_angles(bearings, model.dims)[None, :, :], z_hat[:, rows])
    s_rows = s[:, rows]
    if m == 1:  # (1, 1) systems: the division and log LAPACK's solve and slogdet come to, without a call per matrix
        d2 = nu[..., 0] * (nu[..., 0] / s_rows[..., 0, 0])
        logdet = np.log(2 * math.pi * s_rows[..., 0, 0])
    else:
        d2 = np.einsum("tha,tha->th", nu, np.linalg.solve(s_rows, nu[..., None])[..., 0])
        _, logdet = np.linalg.slogdet(2 * math.pi * s_rows)
    cost = 0.5 * d2 + 0.5 * logdet + math.log(model.clutter_density * (1 - model.pd) / model.pd)
    return np.asarray(cost, dtype=float), np.asarray(d2, dtype=float)


@dataclass(frozen=True)
class Claims:
    """What the tracks claimed: rows per track, and per (track, row) the cost, whether gated, and ``worth``
    (the cost where the pair is worth making, else 0), all (T, H)."""

    rows: list[list[int]]
    worth: FloatArray
    cost: FloatArray
    gated: NDArray[np.bool_]


def claim(bearings: Bearings, positions_m: FloatArray, covariances_m2: FloatArray, model: ClaimModel,
          priority: list[list[int]]) -> Claims:
    """Rows of ``bearings`` each track claims (one per sensor at most), by sensor and priority class.

    ``priority`` lists track indices class by class (e.g. confirmed, then tentative): a class chooses among
    the detections the classes before it left. ``Claims.rows``: per track (index into ``positions_m``).
    """
    claimed: list[list[int]] = [[] for _ in range(len(positions_m))]
    if not len(bearings) or not len(positions_m):
        empty = np.zeros((len(positions_m), len(bearings)))
        return Claims(claimed, empty, empty, empty > 0)
    cost, d2 = pair_costs(bearings, positions_m, covariances_m2, model)
    gated = d2 <= model.gate
    worth = np.where(gated & (cost < 0), cost, 0.0)
    taken = np.zeros(len(bearings), dtype=bool)
    starts = bearings.starts()
    busy = np.zeros(len(bearings.observations), dtype=bool)  # sensors with a second detection
    busy[bearings.obs[1:][(np.diff(bearings.obs) == 0) & (np.diff(bearings.det) != 0)]] = True
    single = np.flatnonzero(~busy[bearings.obs])
    _claim_single(single, bearings.obs[single], worth, priority, claimed)
    for o in np.flatnonzero(busy):  # sensors with several detections: an assignment each
        rows = np.arange(starts[o], starts[o + 1])
        _claim_sensor(rows, bearings.det[rows], worth, taken, priority, claimed)
    for track_rows in claimed:
        track_rows.sort()  # one row per sensor at most: in sensor order
    return Claims(claimed, worth, cost, gated)


def _claim_single(rows: IntArray, sensor: IntArray, worth: FloatArray, priority: list[list[int]],
                  claimed: list[list[int]]) -> None:
    """Every sensor with one detection at once (the common case; hundreds of sensors per site).

    ``rows`` (grouped by sensor) are those sensors' hypotheses, ``sensor`` their sensors. With one column the
    assignment is the track and hypothesis of least cost, if it pays (< 0); else the next class may take it.
    """
    for tracks in priority:
        if not tracks or not len(rows):
            continue
        sub = worth[np.asarray(tracks, dtype=np.intp)][:, rows]
        best_track = np.argmin(sub, axis=0)
        best = sub[best_track, np.arange(len(rows))]
        order = np.lexsort((best, sensor))  # stable: per sensor its cheapest hypothesis, the first of ties
        heads = order[np.r_[True, np.diff(sensor[order]) != 0]]
        won = heads[best[heads] < 0]
        for k, row in zip(best_track[won].tolist(), rows[won].tolist(), strict=True):
            claimed[tracks[k]].append(row)
        keep = ~np.isin(sensor, sensor[won])
        rows, sensor = rows[keep], sensor[keep]


def _claim_sensor(rows: IntArray, dets: IntArray, worth: FloatArray, taken: NDArray[np.bool_],
                  priority: list[list[int]], claimed: list[list[int]]) -> None:
    """One sensor: each priority class in turn takes the detections that pay best (both hypotheses' best)."""
    columns = np.unique(dets)
    for tracks in priority:
        if not tracks:
            continue
        free = [c for c in columns if not taken[rows[dets == c]].any()]
        if not free:
            return
        best_row = np.zeros((len(tracks), len(free)), dtype=np.intp)
        benefit = np.zeros((len(tracks), len(free)))
        for j, c in enumerate(free):
            hyp = rows[dets == c]
            sub = worth[np.ix_(tracks, hyp)]
            k = np.argmin(sub, axis=1)
            best_row[:, j] = hyp[k]
            benefit[:, j] = sub[np.arange(len(tracks)), k]
        for i, j in zip(*linear_sum_assignment(benefit), strict=True):
            if benefit[i, j] < 0:
                row = int(best_row[i, j])
                claimed[tracks[i]].append(row)
                taken[rows[dets == free[j]]] = True


def scan_llr(costs: FloatArray, n_sensors: int, model: ClaimModel) -> float:
    """Log-likelihood ratio "a source is here" vs "nothing is" of one track's scan.

    ``costs`` (K,) are the track's claimed pairs' costs; each of the ``n_sensors`` sensors either heard the
    source (a claimed bearing: ``log(Pd g / lambda)`` = ``-c + log(1 - Pd)``) or missed it (``log(1 - Pd)``).
    """
    return float(-np.sum(costs) + n_sensors * math.log(1 - model.pd))
