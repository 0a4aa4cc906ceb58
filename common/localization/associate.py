"""Scalable multi-source association: greedy robust consensus over pairwise ray intersections.

Every pair of detections from different sensors whose rays cross in front of both is a candidate source.
A candidate is scored by the truncated cost sum_i min(z_i^2, g^2), where z_i is the normalised residual of
sensor i's best-fitting unused detection and g the gate (in sigmas): inliers count by their fit, missing or
spurious detections cost a constant. The best candidate is refined by ML on its inliers and re-gated
against the refined estimate and its uncertainty (:func:`.assign.inflated_sq`); it is accepted if at least
``min_sensors`` sensors agree, and its detections are marked used. This repeats until no candidate reaches
``min_sensors`` inliers (or ``n_sources`` are found), so the number of sources need not be known and missed
or spurious detections only lower a candidate's support. Finally all sources are polished jointly
(:func:`.assign.polish`): per-sensor optimal assignment with a missed-detection cost, batched ML, repeated,
which undoes greedy choices made before later sources were known and re-admits borderline sensors.
Cost: O(C N M) once for C ~ N partners M^2 candidates plus O(C N) per source, polynomial in N and M.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import bdtrc

from .assign import assign, gate_sq, inflated_sq, polish
from .checks import finish
from .detections import DetectionTable, candidates
from .estimate import Estimate
from .ml import levenberg_marquardt
from .model import FloatArray, covariance_from, information_from, linearise
from .scoring import plane_minimum, plane_residuals

IntArray = NDArray[np.intp]

__all__ = ["associate", "chance_support", "gate_sq"]

# The search only needs its fits to gate with; the joint polish solves to the full precision.
SEARCH_TOL_M = 1e-3
# Sources a second search may propose among the detections the first polish left unassigned.
RECOVER = 2
Polished = tuple[FloatArray, FloatArray, IntArray]  # positions (S, d), covariances (S, d, d), assignment (S, N)


def _gate(tab: DetectionTable, point_m: FloatArray, cov_m2: FloatArray, used: NDArray[np.bool_],
          g2: float) -> IntArray:
    """Best unused detection per sensor within the gate of the estimate (point, covariance); -1 if none."""
    z2 = np.where(used, np.inf, inflated_sq(tab, point_m[None], cov_m2[None])[0])  # (N, M)
    best = np.argmin(z2, axis=1)
    ok = z2[np.arange(len(best)), best] < g2
    return np.where(ok, best, -1).astype(np.intp)


def _refine(tab: DetectionTable, point_m: FloatArray, choice: IntArray, used: NDArray[np.bool_],
            g2: float) -> tuple[FloatArray, FloatArray, IntArray]:
    """ML on a candidate's inliers ``choice`` (N,) from the candidate, re-gated against the fit and its
    covariance. Returns the position (d,) (NaN if the fit failed), its covariance (d, d) and the inliers."""
    d = tab.dims
    if np.sum(choice >= 0) < 2:
        return np.full(d, np.nan), np.full((d, d), np.nan), choice
    problem = tab.problem(choice)
    r = levenberg_marquardt(problem, point_m[None], tol_m=SEARCH_TOL_M)[0]
    if not np.all(np.isfinite(r)):
        return np.full(d, np.nan), np.full((d, d), np.nan), choice
    cov = covariance_from(information_from(linearise(problem, r)))[0][0]
    return r[0], cov, _gate(tab, r[0], cov, used, g2)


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
    return float(bdtrc(support - 3, len(m) - 2, p)) if support > 2 else 1.0


def _search(tab: DetectionTable, pts: FloatArray, z2: FloatArray, used: NDArray[np.bool_], n_sources: int | None,
            min_sensors: int, gate: float, false_alarm: float | None,
            seed_support: int | None = None) -> tuple[list[FloatArray], list[FloatArray]]:
    """The greedy consensus loop over candidates ``pts`` (C, d) with residuals ``z2`` (M, C, N, overwritten)
    and the detections not ``used`` (N, M; updated in place): positions (d,) and covariances (d, d) of the
    sources found, in order. A candidate is refined if ``seed_support`` (default ``min_sensors``) sensors
    are within the gate of the candidate point itself, and accepted if ``min_sensors`` are within the gate
    of its fit."""
    seed = min_sensors if seed_support is None else seed_support
    found: list[FloatArray] = []
    covs: list[FloatArray] = []
    g2 = gate_sq(tab, gate)
    for j in range(len(z2)):
        z2[j][:, used[:, j]] = np.inf
    best, arg = plane_minimum(z2)  # (C, N)
    while len(pts) and (n_sources is None or len(found) < n_sources):
        alive = np.sum(best < g2, axis=1) >= seed  # support only falls: drop the rest for good
        if not alive.all():
            pts, best, arg, z2 = pts[alive], best[alive], arg[alive], z2[:, alive]
        if len(pts) == 0:
            break
        c = int(np.argmin(np.sum(np.minimum(best, g2), axis=1)))
        r, cov, choice = _refine(tab, pts[c], np.where(best[c] < g2, arg[c], -1), used, g2)
        k = int(np.sum(choice >= 0))
        if k < min_sensors or not np.all(np.isfinite(r)):
            best[c] = np.inf  # this candidate does not survive refinement: never try it again
            continue
        if false_alarm is not None and chance_support(tab, used, k, gate) > false_alarm:
            break  # the best remaining candidate is explained by clutter: so is every other
        found.append(r)
        covs.append(cov)
        hit = np.flatnonzero(choice >= 0)
        taken = np.zeros_like(used)
        taken[hit, choice[hit]] = True
        sensor, slot = np.nonzero(tab.spent(taken) & ~used)  # with their exclusive twins
        used[sensor, slot] = True
        z2[slot, :, sensor] = np.inf
        best, arg = plane_minimum(z2)  # cheaper than patching the stale minima by fancy indexing
    return found, covs


def _used_by_others(tab: DetectionTable, assignment: IntArray, s: int | None = None) -> NDArray[np.bool_]:
    """Detections (N, M) that are padding or spent by a source (other than ``s``), exclusive twins included."""
    used = np.zeros_like(tab.valid)
    others = assignment if s is None else np.delete(assignment, s, axis=0)
    src, sensor = np.nonzero(others >= 0)
    used[sensor, others[src, sensor]] = True
    return tab.spent(used) | ~tab.valid


def _own_support(z2: FloatArray, assignment: IntArray, s: int, g2: float, group: IntArray | None) -> int:
    """Sensors at which source ``s`` explains a detection that would be clutter without it.

    ``z2`` (S, N, M) and ``assignment`` (S, N) as from :func:`.assign.assign`. Without s each sensor is
    assigned again: a ghost at a crossing of real rays only takes bearings the real sources take back, a
    real source's bearings (even within the gate of a neighbour that has its own) stay unexplained.
    ``group`` (N, M) as in :func:`.assign.assign`.
    """
    without = assign(np.delete(z2, s, axis=0), g2, group)
    return int(np.count_nonzero(assignment >= 0)) - int(np.count_nonzero(without >= 0))


def _recover(tab: DetectionTable, pts: FloatArray, z2: FloatArray, state: Polished, n_sources: int | None,
             min_sensors: int, gate: float, false_alarm: float | None) -> Polished:
    """Second search among the detections the polish left unassigned, then a joint polish with the sources
    found there (up to ``RECOVER``), which gives back bearings a source grabbed before its neighbour was
    known; a recovered source is kept if its polished support passes the clutter test."""
    positions, cov, assignment = state
    room = RECOVER if n_sources is None else min(RECOVER, n_sources - len(positions))
    if room <= 0:
        return state
    used = _used_by_others(tab, assignment)
    # A known count not yet reached also tries candidates whose third ray misses the gate of the bare
    # intersection but meets that of the fit (few sensors: the pair intersection is poorly placed).
    found, covs = _search(tab, pts, z2, used, room, min_sensors, gate, None, None if n_sources is None else 2)
    if not found:
        return state
    positions, cov, assignment = polish(tab, np.concatenate([positions, np.stack(found)]),
                                        np.concatenate([cov, np.stack(covs)]), gate_sq(tab, gate))
    keep = np.ones(len(positions), dtype=bool)
    z2_all = inflated_sq(tab, positions, cov)  # (S, N, M)
    for s in range(len(state[0]), len(positions)):
        k = _own_support(z2_all, assignment, s, gate_sq(tab, gate), tab.group)
        clutter = false_alarm is not None and n_sources is None and \
            chance_support(tab, _used_by_others(tab, assignment, s), k, gate) > false_alarm
        keep[s] = k >= min_sensors and not clutter
    if keep.all():
        return positions, cov, assignment
    return polish(tab, positions[keep], cov[keep], gate_sq(tab, gate))


def associate(
    tab: DetectionTable, *, n_sources: int | None = None, min_sensors: int = 3, gate_sigma: float = 3.0,
    max_range_m: float = 1000.0, partners: int | None = 4, false_alarm: float | None = 1e-3,
    priors_m: FloatArray | None = None, anchors: int | None = None,
) -> tuple[list[Estimate], IntArray]:
    """Greedy association of unlabelled detections to sources, then a joint polish.

    ``partners`` and ``anchors`` bound the candidate pairs (see :func:`.detections.candidates`); ``priors_m``
    (P, d) are further candidates (e.g. a tracker's predictions), tried like any ray intersection. When
    ``n_sources`` is unknown, a source is only accepted if clutter would give its support with probability
    below ``false_alarm`` (:func:`chance_support`); None disables the test.

    Returns
    -------
    estimates : list of Estimate
        One ML estimate per source found, best supported first.
    assignment : ndarray of int, shape (S, N)
        Detection index of each sensor used by each source, -1 where the sensor did not contribute.
    """
    n = len(tab.positions_m)
    pts = candidates(tab, partners, anchors)
    if priors_m is not None:
        pts = np.concatenate([priors_m, pts])
    z2 = plane_residuals(tab, pts)
    found, covs = _search(tab, pts, z2.copy(), ~tab.valid, n_sources, min_sensors, gate_sigma,
                          false_alarm if n_sources is None else None)
    d = tab.dims
    state: Polished = (np.zeros((0, d)), np.zeros((0, d, d)), np.zeros((0, n), dtype=np.intp))
    if found:
        state = polish(tab, np.stack(found), np.stack(covs), gate_sq(tab, gate_sigma))
    elif n_sources is None:
        return [], state[2]
    positions, _, assignment = _recover(tab, pts, z2, state, n_sources, min_sensors, gate_sigma, false_alarm)
    keep = np.sum(assignment >= 0, axis=1) >= min_sensors  # a source may lose its support to another
    return [finish(tab.problem(a), r, "ml", max_range_m=max_range_m, refuse_vague=True) for r, a in
            zip(positions[keep], assignment[keep], strict=True)], assignment[keep]
