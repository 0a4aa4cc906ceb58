"""Births: sources located from the bearings no track claimed, kept apart from the live tracks.

Only whole detections go on (if a track claimed one hypothesis of a mirror pair, the other is gone too).
The multi-source localizer (``common.localization.locate_sources`` via ``association.associate``) finds
candidates among them with at least ``min_sensors`` sensors and a false-alarm test, so two rays crossing
are not a source where three sensors could have confirmed it. A candidate whose bearings fit a live track's
predicted bearings (chi-square over its members, in bearing space) is that track's, not a new source.
A sensor the candidate sits on (``WITNESS_RANGE_M``) does not count towards ``min_sensors``, nor does a
linear array so close to it that its front and back bearings both fit there (``blind_witnesses``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from doanet.services.fusion.association import AssociationSettings, associate
from doanet.services.fusion.bearing_model import bearing_noise, predict_bearings, residual
from doanet.services.fusion.claims import ClaimModel, chi2_gate, measured_angles, pair_costs, sensor_arrays
from doanet.services.fusion.observations import Bearings, FloatArray, IntArray

# A source nearer a sensor than this is inside the robot: that sensor's bearing is no witness of a birth.
WITNESS_RANGE_M = 0.2
# blind_witnesses: the other members locate the candidate to this (m); a bearing whose leave-one-out
# prediction is wider than this many of its own sigmas, with both hypotheses inside GATE_SIGMAS, is blind.
LOCATED_M = 1.0
WITNESS_SIGMAS = 3.0
GATE_SIGMAS = 3.0


@dataclass(frozen=True)
class Birth:
    """A candidate source: position (d,) in m, covariance (d, d) in m^2, rows of the group's bearings used."""

    position_m: FloatArray
    covariance_m2: FloatArray
    rows: tuple[int, ...]


def unclaimed(bearings: Bearings, claimed_rows: list[int]) -> IntArray:
    """Rows of every detection none of whose hypotheses was claimed."""
    claimed = np.asarray(claimed_rows, dtype=np.intp)
    taken = np.zeros((len(bearings.observations), int(bearings.det.max(initial=0)) + 1), dtype=bool)
    taken[bearings.obs[claimed], bearings.det[claimed]] = True
    return np.flatnonzero(~taken[bearings.obs, bearings.det]).astype(np.intp)


def subset(bearings: Bearings, rows: IntArray) -> Bearings:
    """The same group's observations with only the hypotheses ``rows``."""
    el = None if bearings.elevation_rad is None else bearings.elevation_rad[rows]
    return Bearings(bearings.observations, bearings.obs[rows], bearings.det[rows], bearings.azimuth_rad[rows], el)


def find_births(bearings: Bearings, claimed_rows: list[int], settings: AssociationSettings, model: ClaimModel,
                tracks_m: FloatArray, tracks_cov_m2: FloatArray) -> list[Birth]:
    """Candidates from the unclaimed bearings that no live track (positions (T, d), covariances) explains."""
    rows = unclaimed(bearings, claimed_rows)
    free = subset(bearings, rows)
    if len(np.unique(free.obs)) < settings.min_sensors:
        return []
    starts = free.starts()
    located = associate(free, replace(settings, method="ml"), None)
    births = []
    for loc in located:
        members = np.array([starts[o] + k for o, k in loc.members], dtype=np.intp)
        est = loc.estimate
        if not est.ok or not np.all(np.isfinite(est.covariance_m2)):
            continue
        if _witnesses(free, members, np.asarray(est.position_m, dtype=float)) < settings.min_sensors:
            continue
        if len(tracks_m) and _explained(free, members, tracks_m, tracks_cov_m2, model):
            continue
        births.append(Birth(np.asarray(est.position_m, dtype=float), np.asarray(est.covariance_m2, dtype=float),
                            tuple(int(rows[r]) for r in members)))
    return births


def _witnesses(free: Bearings, members: IntArray, position_m: FloatArray) -> int:
    """Sensors of a candidate that witness it: not sitting on it, and not blind to it (``blind_witnesses``)."""
    return int(np.sum(_away(free, members, position_m) & ~blind_witnesses(free, members, position_m)))


def blind_witnesses(free: Bearings, members: IntArray, position_m: FloatArray) -> NDArray[np.bool_]:
    """Members (K,) whose detection cannot tell whether the candidate at ``position_m`` (d,) is there.

    A member is blind when the other members locate the candidate (to ``LOCATED_M``) yet its bearing's
    leave-one-out prediction is wider than ``WITNESS_SIGMAS`` of its own noise (the sensor is close to the
    candidate), and both hypotheses of its detection (a linear array's front and back) fall inside that
    prediction's gate: whichever way the array points, it fits. Issue 11's e2e ghost: a kinect 0.47 m from a
    point where two other sensors' rays of different sources crossed, its mirror bearing 'confirming' it.
    A full-azimuth sensor near a source still witnesses it (one hypothesis, pointing at it).
    """
    d = len(position_m)
    z_hat, j, noise, each = bearing_information(free, members, position_m)
    others = each.sum(axis=0)[None] - each
    measured = measured_angles(free, d)
    blind = np.zeros(len(members), dtype=bool)
    for k, row in enumerate(members):
        twins = np.flatnonzero((free.obs == free.obs[row]) & (free.det == free.det[row]))
        lo, hi = np.linalg.eigvalsh(others[k])[[0, -1]]
        if len(twins) < 2 or lo <= 1e-9 * hi or 1.0 / lo > LOCATED_M**2:
            continue  # one hypothesis, or the others do not locate the candidate: this bearing is what does
        pred = j[k] @ np.linalg.inv(others[k]) @ j[k].T + noise[k] * np.eye(d - 1)  # (m, m) rad^2
        if float(np.max(np.linalg.eigvalsh(pred))) <= (1 + WITNESS_SIGMAS**2) * noise[k]:
            continue
        nu = residual(measured[twins], z_hat[k][None, :])
        d2 = np.einsum("ha,ha->h", nu, np.linalg.solve(pred, nu.T).T)
        blind[k] = bool(np.all(d2 <= GATE_SIGMAS**2))
    return blind


def bearing_information(bearings: Bearings, rows: IntArray | list[int], position_m: FloatArray) -> \
        tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """What ``rows``' bearings (K) say about a point ``position_m`` (d,): their predicted angles (K, m), Jacobians
    (K, m, d), noise variances (K,) rad^2 and Fisher information (K, d, d)."""
    sensors, sigma, pos_sigma = sensor_arrays(bearings)
    obs = bearings.obs[rows]
    z_hat, jac, rng = predict_bearings(position_m[None, :], sensors[obs])
    noise = bearing_noise(sigma[obs], pos_sigma[obs], rng)[0]
    info = np.einsum("kad,kae->kde", jac[0], jac[0] / noise[:, None, None])
    return z_hat[0], jac[0], noise, np.asarray(info, dtype=float)


def _away(free: Bearings, members: IntArray, position_m: FloatArray) -> NDArray[np.bool_]:
    """Members (K,) whose sensor is more than ``WITNESS_RANGE_M`` from the candidate.

    At a sensor's own position every bearing of that sensor fits, so it adds no evidence: two other
    sensors' rays that happen to cross there (clutter, or two sources' bearings) would make a three-sensor
    birth out of two rays (issue 11: a false track born 0.09 m from a sensor in the 3-source benchmark).
    """
    d = len(position_m)
    sensors = np.array([free.observations[int(free.obs[r])].position_m for r in members]).reshape(-1, 3)
    return np.linalg.norm(sensors[:, :d] - position_m[None, :d], axis=1) > WITNESS_RANGE_M


def _explained(free: Bearings, members: IntArray, tracks_m: FloatArray, tracks_cov_m2: FloatArray,
               model: ClaimModel) -> bool:
    """Whether some track's predicted bearings fit all the candidate's bearings (chi-square over them)."""
    _, d2 = pair_costs(free, tracks_m, tracks_cov_m2, model)
    total = d2[:, members].sum(axis=1)
    return bool(np.any(total <= chi2_gate(model.gate_probability, len(members) * model.angles)))
