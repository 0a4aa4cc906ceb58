"""Births: sources located from the bearings no track claimed, kept apart from the live tracks.

Only whole detections go on (if a track claimed one hypothesis of a mirror pair, the other is gone too).
The multi-source localizer (``common.localization.locate_sources`` via ``association.associate``) finds
candidates among them with at least ``min_sensors`` sensors and a false-alarm test, so two rays crossing
are not a source where three sensors could have confirmed it. A candidate whose bearings fit a live track's
predicted bearings (chi-square over its members, in bearing space) is that track's, not a new source.
A sensor the candidate sits on (``WITNESS_RANGE_M``) does not count towards ``min_sensors``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import chi2

from doanet.services.fusion.association import AssociationSettings, associate
from doanet.services.fusion.claims import ClaimModel, pair_costs
from doanet.services.fusion.observations import Bearings, FloatArray, IntArray

# A source nearer a sensor than this is inside the robot: that sensor's bearing is no witness of a birth.
WITNESS_RANGE_M = 0.2


@dataclass(frozen=True)
class Birth:
    """A candidate source: position (d,) in m, covariance (d, d) in m^2, rows of the group's bearings used."""

    position_m: FloatArray
    covariance_m2: FloatArray
    rows: tuple[int, ...]


def unclaimed(bearings: Bearings, claimed_rows: list[int]) -> IntArray:
    """Rows of every detection none of whose hypotheses was claimed."""
    taken = {(int(bearings.obs[r]), int(bearings.det[r])) for r in claimed_rows}
    keep = [r for r in range(len(bearings)) if (int(bearings.obs[r]), int(bearings.det[r])) not in taken]
    return np.array(keep, dtype=np.intp)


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
    """Sensors of a candidate that are more than ``WITNESS_RANGE_M`` from it.

    At a sensor's own position every bearing of that sensor fits, so it adds no evidence: two other
    sensors' rays that happen to cross there (clutter, or two sources' bearings) would make a three-sensor
    birth out of two rays (issue 11: a false track born 0.09 m from a sensor in the 3-source benchmark).
    """
    d = len(position_m)
    sensors = np.array([free.observations[int(free.obs[r])].position_m for r in members]).reshape(-1, 3)
    return int(np.sum(np.linalg.norm(sensors[:, :d] - position_m[None, :d], axis=1) > WITNESS_RANGE_M))


def _explained(free: Bearings, members: IntArray, tracks_m: FloatArray, tracks_cov_m2: FloatArray,
               model: ClaimModel) -> bool:
    """Whether some track's predicted bearings fit all the candidate's bearings (chi-square over them)."""
    _, d2 = pair_costs(free, tracks_m, tracks_cov_m2, model)
    total = d2[:, members].sum(axis=1)
    return bool(np.any(total <= chi2.ppf(model.gate_probability, len(members) * model.angles)))
