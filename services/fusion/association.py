"""Several sources from unlabelled, incomplete bearings: which detection of which sensor belongs to which source.

A polynomial greedy consensus in the spirit of Algorithm 1 (thesis section 4.4): candidate points are
the ray intersections of pairs of (at most ``anchors``) sensors plus any prior points (the tracker's
predictions); the candidate that the most sensors agree with (a bearing within ``gate_sigma`` of the
direction to it; fewest squared residuals on ties) is localized with the configured method on those
sensors' bearings, and every detection it used is removed before the next round — each DOA is used at
most once, a sensor may hear only some of the sources, and spurious bearings simply find no partner.
The mirror hypothesis of a ``front_back`` detection is removed together with it.

:func:`associate` wraps ``common.localization.localize``. :func:`associate_library` hands the same
bearings to ``common.localization.locate_sources`` instead (its greedy consensus; no priors, all ray
pairs as candidates, mirror hypotheses as extra detections of which only the first used one counts).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from common.localization import Estimate, Method, localize, locate_sources
from services.fusion.observations import Bearings, FloatArray

MIN_CROSSING_SIN = float(np.sin(np.deg2rad(2.0)))  # near-parallel ray pairs make no useful candidate
TRIES_PER_ROUND = 3


@dataclass(frozen=True)
class AssociationSettings:
    """How sources are found in one group; ``options`` go to ``localize`` (range_m, precision_m, ...)."""

    dims: int = 2
    method: Method = "ml"
    min_sensors: int = 2
    gate_sigma: float = 3.0
    max_sources: int = 8
    anchors: int = 8
    options: dict[str, Any] = field(default_factory=dict)
    associator: str = "consensus"


@dataclass(frozen=True)
class Located:
    """One source: its estimate and the (observation, hypothesis) pairs it was computed from."""

    estimate: Estimate
    members: tuple[tuple[int, int], ...]


class Table:
    """All hypotheses of a group with the per-sensor values spread to rows; ``used`` marks spent detections."""

    def __init__(self, bearings: Bearings, dims: int) -> None:
        obs = bearings.observations
        self.obs, self.det = bearings.obs, bearings.det
        self.pos = np.array([o.position_m[:dims] for o in obs], dtype=float).reshape(-1, dims)[self.obs]
        self.az, self.el = bearings.azimuth_rad, bearings.elevation_rad
        self.sigma = np.array([o.sigma_rad for o in obs], dtype=float)[self.obs]
        self.psig = np.array([o.position_sigma_m for o in obs], dtype=float)[self.obs]
        self.starts = np.flatnonzero(np.r_[True, self.obs[1:] != self.obs[:-1]])
        self.hyp = np.arange(len(self.obs)) - np.repeat(self.starts, np.diff(np.r_[self.starts, len(self.obs)]))
        self.used = np.zeros(len(self.obs), dtype=bool)

    def directions(self, rows: NDArray[np.intp]) -> FloatArray:
        az = self.az[rows]
        if self.el is None:
            return np.stack([np.cos(az), np.sin(az)], axis=-1)
        el = self.el[rows]
        return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)

    def z2(self, points_m: FloatArray) -> FloatArray:
        """Squared normalised angular residual (P, H) of every hypothesis at each point; inf once used."""
        off = points_m[:, None, :] - self.pos[None]
        h2 = np.maximum(off[..., 0] ** 2 + off[..., 1] ** 2, 1e-18)
        da = np.angle(np.exp(1j * (np.arctan2(off[..., 1], off[..., 0]) - self.az)))
        z2 = da**2 / (self.sigma**2 + self.psig**2 / h2)
        if self.el is not None:
            rho2 = h2 + off[..., 2] ** 2
            de = np.arctan2(off[..., 2], np.sqrt(h2)) - self.el
            z2 = z2 + de**2 / (self.sigma**2 + self.psig**2 / rho2)
        z2[:, self.used] = np.inf
        return np.asarray(z2, dtype=float)


def associate(bearings: Bearings, settings: AssociationSettings,
              priors: list[FloatArray] | None = None) -> list[Located]:
    """Find up to ``max_sources`` sources in one group (deterministic: no randomness, stable orders).

    ``Located.members`` are (observation index, hypothesis index within that observation) pairs.
    """
    if len(np.unique(bearings.obs)) < settings.min_sensors:
        return []
    table = Table(bearings, settings.dims)
    found: list[Located] = []
    while len(found) < settings.max_sources:
        result = _one_round(table, settings, priors or [])
        if result is None:
            break
        located, rows = result
        found.append(located)
        for h in rows:  # the detection is spent, its mirror hypothesis with it
            table.used |= (table.obs == table.obs[h]) & (table.det == table.det[h])
    return found


def associate_library(bearings: Bearings, settings: AssociationSettings,
                      priors: list[FloatArray] | None = None) -> list[Located]:
    """The same contract as :func:`associate`, computed by ``locate_sources`` (``priors`` are not used)."""
    n = len(bearings.observations)
    if len(np.unique(bearings.obs)) < settings.min_sensors:
        return []
    table = Table(bearings, settings.dims)
    rows = [np.flatnonzero(table.obs == o) for o in range(n)]
    el = None if table.el is None else [table.el[r] for r in rows]
    result = locate_sources(np.array([o.position_m[: settings.dims] for o in bearings.observations]),
                            [table.az[r] for r in rows], [o.sigma_rad for o in bearings.observations],
                            elevation_rad=el, position_sigma_m=[o.position_sigma_m for o in bearings.observations],
                            min_sensors=settings.min_sensors, gate_sigma=settings.gate_sigma, false_alarm=None,
                            n_sources=None)
    found: list[Located] = []
    spent: set[tuple[int, int]] = set()
    for estimate, picks in zip(result.estimates, result.assignment, strict=True):
        members = [(o, int(k)) for o, k in enumerate(picks) if k >= 0
                   and (o, int(table.det[rows[o][k]])) not in spent]  # a mirror twin of a used detection
        spent |= {(o, int(table.det[rows[o][k]])) for o, k in members}
        if len(members) >= settings.min_sensors and estimate.ok:
            found.append(Located(estimate, tuple(members)))
    return found[: settings.max_sources]


def _one_round(table: Table, settings: AssociationSettings,
               priors: list[FloatArray]) -> tuple[Located, NDArray[np.intp]] | None:
    points = _candidates(table, settings, priors)
    if not len(points):
        return None
    best = _best_per_observation(table, table.z2(points))
    gate2 = settings.gate_sigma**2
    inliers = (best <= gate2).sum(axis=1)
    cost = np.minimum(best, gate2).sum(axis=1)
    order = np.lexsort((cost, -inliers))
    for c in order[:TRIES_PER_ROUND]:
        if inliers[c] < settings.min_sensors:
            break
        located = _localize_at(table, settings, points[c])
        if located is not None:
            return located
    return None


def _best_per_observation(table: Table, z2: FloatArray) -> FloatArray:
    """(P, N) smallest residual over each observation's hypotheses."""
    return np.asarray(np.minimum.reduceat(z2, table.starts, axis=1), dtype=float)


def _inlier_rows(table: Table, point: FloatArray, gate2: float) -> NDArray[np.intp]:
    """Per observation, its best hypothesis at ``point`` if within the gate; row indices, by observation."""
    z2 = table.z2(point[None])[0]
    order = np.lexsort((z2, table.obs))
    first = order[np.r_[True, table.obs[order][1:] != table.obs[order][:-1]]]
    return np.asarray(first[z2[first] <= gate2], dtype=np.intp)


def _localize_at(table: Table, settings: AssociationSettings,
                 point: FloatArray) -> tuple[Located, NDArray[np.intp]] | None:
    gate2 = settings.gate_sigma**2
    rows = _inlier_rows(table, point, gate2)
    result = None
    for _ in range(3):  # localize on the candidate's inliers, then on the estimate's until they settle
        if len(rows) < settings.min_sensors:
            break
        est = localize(table.pos[rows], table.az[rows], table.sigma[rows],
                       elevation_rad=None if table.el is None else table.el[rows], method=settings.method,
                       position_sigma_m=table.psig[rows], **settings.options)
        if not est.ok:
            break
        result = Located(est, tuple((int(table.obs[h]), int(table.hyp[h])) for h in rows)), rows
        again = _inlier_rows(table, np.asarray(est.position_m), gate2)
        if np.array_equal(again, rows):
            break
        rows = again
    return result


def _candidates(table: Table, settings: AssociationSettings, priors: list[FloatArray]) -> FloatArray:
    """Prior points plus the forward intersections of free hypotheses of pairs of anchor observations."""
    free = np.flatnonzero(~table.used)
    owners = np.unique(table.obs[free])
    if len(owners) > settings.anchors:
        owners = owners[np.round(np.linspace(0, len(owners) - 1, settings.anchors)).astype(np.intp)]
    rows = free[np.isin(table.obs[free], owners)]
    i, j = np.triu_indices(len(rows), k=1)
    i, j = rows[i], rows[j]
    keep = table.obs[i] != table.obs[j]
    points = _intersections(table.pos[i[keep]], table.directions(i[keep]), table.pos[j[keep]],
                            table.directions(j[keep]))
    prior = np.array([p[: settings.dims] for p in priors], dtype=float).reshape(-1, settings.dims)
    return np.concatenate([prior, points])


def _intersections(pa: FloatArray, ua: FloatArray, pb: FloatArray, ub: FloatArray) -> FloatArray:
    """Closest points of ray pairs (midpoint in 3-D), kept where both rays point forward and cross well."""
    w = pa - pb
    b = np.sum(ua * ub, axis=-1)
    d, e = np.sum(ua * w, axis=-1), np.sum(ub * w, axis=-1)
    denom = 1.0 - b**2
    good = denom > MIN_CROSSING_SIN**2
    denom = np.where(good, denom, 1.0)
    t, s = (b * e - d) / denom, (e - b * d) / denom
    good &= (t > 0) & (s > 0)
    mid = 0.5 * (pa + t[:, None] * ua + pb + s[:, None] * ub)
    return np.asarray(mid[good], dtype=float)
