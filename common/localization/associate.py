"""Scalable multi-source association: greedy robust consensus over pairwise ray intersections.

Every pair of detections from different sensors whose rays cross in front of both is a candidate source.
A candidate is scored by the truncated cost sum_i min(z_i^2, g^2), where z_i is the normalised residual of
sensor i's best-fitting unused detection and g the gate (in sigmas): inliers count by their fit, missing or
spurious detections cost a constant. The best candidate is refined by ML on its inliers, re-gated and
refined again, accepted if at least ``min_sensors`` sensors agree, and its detections are marked used.
This repeats until no candidate reaches ``min_sensors`` inliers (or ``n_sources`` are found), so the
number of sources need not be known and missed or spurious detections only lower a candidate's support.
Cost: O(C N M) once for C ~ (N M)^2 / 2 candidates plus O(C N) per source, polynomial in N and M.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.stats import binom, norm
from scipy.stats import chi2 as chi2_dist

from .checks import finish
from .detections import DetectionTable, candidates
from .estimate import Estimate
from .ml import levenberg_marquardt, robust_start
from .model import FloatArray

IntArray = NDArray[np.intp]


def gate_sq(tab: DetectionTable, gate: float) -> float:
    """Threshold on a detection's squared normalised residual with the coverage of +-gate sigma in 1-D.

    A 3-D detection has two angles, so its residual is chi^2 with 2 degrees of freedom: gating it at gate^2
    would drop inliers about four times as often as in 2-D.
    """
    dof = 1 if tab.elevation_rad is None else 2
    return float(chi2_dist.ppf(2.0 * norm.cdf(gate) - 1.0, dof))


def _gate(tab: DetectionTable, point_m: FloatArray, used: NDArray[np.bool_], gate: float) -> IntArray:
    """Best unused detection per sensor within the gate at ``point_m``, -1 where none; shape (N,)."""
    z2 = np.where(used, np.inf, tab.normalised_sq(point_m[None])[:, 0, :].T)  # (N, M)
    best = np.argmin(z2, axis=1)
    ok = z2[np.arange(len(best)), best] < gate_sq(tab, gate)
    return np.where(ok, best, -1).astype(np.intp)


def _refine(tab: DetectionTable, choice: IntArray, used: NDArray[np.bool_], gate: float,
            rounds: int = 2) -> tuple[FloatArray, IntArray]:
    """ML on the chosen detections, re-gated ``rounds`` times; returns the position (d,) and final choice."""
    r = np.full(tab.dims, np.nan)
    for _ in range(rounds):
        if np.sum(choice >= 0) < 2:
            break
        problem = tab.problem(choice)
        start = r if np.all(np.isfinite(r)) else _start(tab, choice)
        r = levenberg_marquardt(problem, start[None])[0][0]
        if not np.all(np.isfinite(r)):
            break
        choice = _gate(tab, r, used, gate)
    return r, choice


def _start(tab: DetectionTable, choice: IntArray) -> FloatArray:
    return robust_start(tab.problem(choice))[0][0]


def chance_support(tab: DetectionTable, used: NDArray[np.bool_], support: int, gate: float) -> float:
    """Probability that clutter alone gives ``support`` sensors within the gate of a pair's intersection.

    An unused detection uniform in azimuth falls in a gate of +-gate sigma with probability
    w = gate sigma / pi; a sensor with m unused detections agrees by chance with p = 1 - (1 - w)^m. Beyond
    the two rays that define a candidate, support - 2 of the other N - 2 sensors must agree: a binomial
    tail with the mean p (in 3-D the elevation gate makes p smaller, so this is conservative).
    """
    w = np.minimum(1.0, gate * tab.sigma_rad / np.pi)
    m = np.sum(~used, axis=1)
    p = float(np.mean(1.0 - (1.0 - w) ** m))
    return float(binom.sf(support - 3, len(m) - 2, p)) if support > 2 else 1.0


def associate(
    tab: DetectionTable, *, n_sources: int | None = None, min_sensors: int = 3, gate_sigma: float = 3.0,
    max_range_m: float = 1000.0, partners: int | None = 4, false_alarm: float | None = 1e-3,
) -> tuple[list[Estimate], IntArray]:
    """Greedy association of unlabelled detections to sources.

    ``partners`` bounds the candidate pairs (see :func:`.detections.candidates`). When ``n_sources`` is
    unknown, a source is only accepted if clutter would give its support with probability below
    ``false_alarm`` (:func:`chance_support`); None disables the test.

    Returns
    -------
    estimates : list of Estimate
        One ML estimate per source found, best supported first.
    assignment : ndarray of int, shape (S, N)
        Detection index of each sensor used by each source, -1 where the sensor did not contribute.
    """
    pts = candidates(tab, partners)
    estimates: list[FloatArray] = []
    rows: list[IntArray] = []
    used = ~tab.valid.copy()
    g2 = gate_sq(tab, gate_sigma)
    z2 = tab.normalised_sq(pts)  # (M, C, N); entries of used detections are set to inf as we go
    for i, m in zip(*np.nonzero(used), strict=True):
        z2[m, :, i] = np.inf
    best, arg = np.min(z2, axis=0), np.argmin(z2, axis=0)  # (C, N)
    while len(pts) and (n_sources is None or len(rows) < n_sources):
        alive = np.sum(best < g2, axis=1) >= min_sensors  # support only falls: drop the rest for good
        if not alive.all():
            pts, best, arg = pts[alive], best[alive], arg[alive]
            z2 = z2[:, alive]
        if len(pts) == 0:
            break
        c = int(np.argmin(np.sum(np.minimum(best, g2), axis=1)))
        r, choice = _refine(tab, _gate(tab, pts[c], used, gate_sigma), used, gate_sigma)
        k = int(np.sum(choice >= 0))
        if k < min_sensors or not np.all(np.isfinite(r)):
            best[c] = np.inf  # this candidate does not survive refinement: never try it again
            continue
        if n_sources is None and false_alarm is not None and chance_support(tab, used, k, gate_sigma) > false_alarm:
            break  # the best remaining candidate is explained by clutter: so is every other
        rows.append(choice)
        estimates.append(r)
        hit = np.flatnonzero(choice >= 0)
        used[hit, choice[hit]] = True
        z2[choice[hit], :, hit] = np.inf
        stale = arg[:, hit] == choice[hit][None, :]  # only these (candidate, sensor) minima changed
        cc, ii = np.nonzero(stale)
        best[cc, hit[ii]] = np.min(z2[:, cc, hit[ii]], axis=0)
        arg[cc, hit[ii]] = np.argmin(z2[:, cc, hit[ii]], axis=0)
    if not rows:
        return [], np.zeros((0, len(tab.positions_m)), dtype=np.intp)
    positions, assignment = _reassign(tab, np.stack(estimates), gate_sigma, min_sensors)
    keep = np.sum(assignment >= 0, axis=1) >= min_sensors  # a source may lose its support to another
    return [finish(tab.problem(a), r, "ml", max_range_m=max_range_m) for r, a in
            zip(positions[keep], assignment[keep], strict=True)], assignment[keep]


def _reassign(tab: DetectionTable, positions_m: FloatArray, gate: float, min_sensors: int,
              rounds: int = 2) -> tuple[FloatArray, IntArray]:
    """Jointly re-assign each sensor's detections to the found sources (one-to-one per sensor, gated),
    then re-solve each source; this undoes greedy choices made before later sources were known."""
    n = len(tab.positions_m)
    assignment = np.full((len(positions_m), n), -1, dtype=np.intp)
    for _ in range(rounds):
        g2 = gate_sq(tab, gate)
        z2 = np.minimum(tab.normalised_sq(positions_m), g2).transpose(1, 2, 0)  # (S, N, M), clipped
        assignment[:] = -1
        for i in range(n):
            src, det = linear_sum_assignment(z2[:, i, :])
            hit = z2[src, i, det] < g2
            assignment[src[hit], i] = det[hit]
        for s in range(len(positions_m)):
            if np.sum(assignment[s] >= 0) >= min_sensors:
                r = levenberg_marquardt(tab.problem(assignment[s]), positions_m[s][None])[0][0]
                if np.all(np.isfinite(r)):
                    positions_m[s] = r
    return positions_m, assignment
