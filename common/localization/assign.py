"""Joint assignment of unlabelled detections to known source positions, and batched refinement.

Given S source positions with covariances, every detection j of sensor i gets a squared normalised residual
z^2 against every source s, with the predicted bearing's variance sigma_i^2 (plus the sensor-position term)
plus g^T P_s g, where g is the gradient of the bearing with respect to the source position and P_s the
source's covariance: a bearing is gated against the uncertain estimate, not against a point. Each sensor
then assigns its detections to sources one-to-one, minimising the summed z^2 with a missed-detection cost
g^2 (the gate), and all sources are re-solved by ML in one batch. Alternating the two is a coordinate
descent on the joint likelihood of positions and assignment (section 4.4 without the enumeration).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.special import erfc

from .detections import DetectionTable
from .ml import levenberg_marquardt
from .model import FloatArray, Problem, covariance_from, effective_sigma, information_from, jacobian, linearise, wrap

IntArray = NDArray[np.intp]


def gate_sq(tab: DetectionTable, gate: float) -> float:
    """Threshold on a detection's squared normalised residual with the coverage of +-gate sigma in 1-D.

    A 3-D detection has two angles, so its residual is chi^2 with 2 degrees of freedom, whose quantile at
    coverage q = 1 - erfc(gate / sqrt 2) is -2 ln(1 - q); gating it at gate^2 would drop inliers about four
    times as often as in 2-D.
    """
    if tab.elevation_rad is None:
        return float(gate * gate)
    return float(-2.0 * np.log(erfc(gate / np.sqrt(2.0))))


def batch_problem(tab: DetectionTable, assignment: IntArray) -> Problem:
    """One single-source problem per row of ``assignment`` (S, N) over all N sensors, batched (B = S).

    Sensors without a detection for a source get an infinite sigma, i.e. zero weight in every sum.
    """
    s, n = assignment.shape
    rows = np.broadcast_to(np.arange(n), (s, n))
    cols = np.maximum(assignment, 0)
    hit = assignment >= 0
    meas = tab.azimuth_rad[rows, cols]
    sig = np.where(hit, tab.sigma_rad[None, :], np.inf)
    if tab.elevation_rad is not None:
        esig = tab.sigma_rad if tab.elevation_sigma_rad is None else tab.elevation_sigma_rad
        meas = np.concatenate([meas, tab.elevation_rad[rows, cols]], axis=1)
        sig = np.concatenate([sig, np.where(hit, esig[None, :], np.inf)], axis=1)
    ps = None if tab.position_sigma_m is None else np.broadcast_to(tab.position_sigma_m, (s, n))
    return Problem(np.broadcast_to(tab.positions_m, (s, n, tab.dims)), meas, sig, ps)


def inflated_sq(tab: DetectionTable, positions_m: FloatArray, cov_m2: FloatArray) -> FloatArray:
    """Squared normalised residual (S, N, M) of every detection against every source; inf where padded.

    Parameters
    ----------
    positions_m : ndarray, shape (S, d)
        Source positions.
    cov_m2 : ndarray, shape (S, d, d)
        Their covariances (zeros gate against the point itself; NaN is treated as zero).
    """
    s, n = len(positions_m), len(tab.positions_m)
    problem = batch_problem(tab, np.zeros((s, n), dtype=np.intp))  # for geometry and sigmas only
    jac = jacobian(problem, positions_m)  # (S, K, d), K = N or 2N
    spread = np.einsum("skd,sde,ske->sk", jac, np.nan_to_num(cov_m2), jac)
    var = effective_sigma(problem, positions_m) ** 2 + np.maximum(spread, 0.0)
    d = tab.positions_m[None] - positions_m[:, None, :]  # sensor minus source: the predicted ray reversed
    pred = np.arctan2(-d[..., 1], -d[..., 0])
    z2 = wrap(tab.azimuth_rad[None] - pred[..., None]) ** 2 / var[:, :n, None]
    if tab.elevation_rad is not None:
        el = np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1]))
        z2 = z2 + (tab.elevation_rad[None] - el[..., None]) ** 2 / var[:, n:, None]
    return np.where(tab.valid[None], z2, np.inf)


def assign(z2: FloatArray, g2: float, group: IntArray | None = None) -> IntArray:
    """Per sensor, the one-to-one assignment of detections to sources of least total cost, shape (S, N).

    ``z2`` (S, N, M) are the costs; a source may instead be missed at cost ``g2`` (so nothing beyond the
    gate is ever assigned), and a detection may stay unused (clutter) at no cost. -1 marks a miss. With
    ``group`` (N, M) (see :class:`.detections.DetectionTable`) the sources are assigned to exclusive groups
    at the cost of a group's best member, which is then the detection used: still optimal, at most one per group.
    """
    if group is None:
        return _one_to_one(z2, g2)
    per_group = np.full((*z2.shape[:2], int(group.max()) + 1), np.inf)
    rows = np.arange(z2.shape[1])
    for j in range(z2.shape[2]):  # a sensor's slot j is in exactly one group: no index repeats
        per_group[:, rows, group[:, j]] = np.minimum(per_group[:, rows, group[:, j]], z2[:, :, j])
    picked = _one_to_one(per_group, g2)
    member = np.argmin(np.where(group[None] == picked[..., None], z2, np.inf), axis=2)
    return np.where(picked >= 0, member, -1).astype(np.intp)


def _one_to_one(z2: FloatArray, g2: float) -> IntArray:
    """:func:`assign` without groups. Where every source's cheapest detection is distinct the row minima are
    optimal; where two sources want the only detection within anyone's gate, the closer takes it; only the
    other sensors where two sources want the same detection are solved by the Hungarian method."""
    s = z2.shape[0]
    best = np.argmin(z2, axis=2)
    inside = np.take_along_axis(z2, best[..., None], axis=2)[..., 0] < g2
    out = np.where(inside, best, -1).astype(np.intp)
    clash = (out[:, None, :] == out[None, :, :]) & inside[:, None, :] & ~np.eye(s, dtype=bool)[..., None]
    clashed = clash.any(axis=(0, 1))
    usable = np.asarray((z2 < g2).any(axis=0))  # (N, M)
    lone = np.flatnonzero(clashed & (usable.sum(axis=1) == 1))  # many sensors x one source heard: vectorised
    if len(lone):
        det = np.argmax(usable[lone], axis=1)
        out[:, lone] = -1
        out[np.argmin(z2[:, lone, det], axis=0), lone] = det
    for i in np.flatnonzero(clashed & (usable.sum(axis=1) > 1)):
        cost = np.hstack([np.minimum(z2[:, i, :], g2), np.where(np.eye(s, dtype=bool), g2, np.inf)])
        src, det = linear_sum_assignment(cost)
        out[src, i] = np.where((det < z2.shape[2]) & (cost[src, det] < g2), det, -1)
    return out


def refine(tab: DetectionTable, positions_m: FloatArray, assignment: IntArray) -> tuple[FloatArray, FloatArray]:
    """ML positions (S, d) of all sources from their assigned detections, in one batch, and their
    Cramér–Rao covariances (S, d, d) (NaN where singular). Rows whose solve fails keep their start."""
    problem = batch_problem(tab, assignment)
    r, _ = levenberg_marquardt(problem, positions_m)
    r = np.where(np.isfinite(r).all(axis=1, keepdims=True), r, positions_m)
    cov, _ = covariance_from(information_from(linearise(problem, r)))
    return r, cov


def polish(tab: DetectionTable, positions_m: FloatArray, cov_m2: FloatArray, g2: float,
           rounds: int = 3) -> tuple[FloatArray, FloatArray, IntArray]:
    """Alternate :func:`assign` and :func:`refine` until the assignment is stable (at most ``rounds``).

    The last assignment is always made against the last fit, so a sensor left out earlier (a borderline
    bearing gated against a poorer estimate) is checked again against the final one.
    Returns positions (S, d), covariances (S, d, d) and the assignment (S, N).
    """
    assignment = assign(inflated_sq(tab, positions_m, cov_m2), g2, tab.group)
    for _ in range(rounds):
        positions_m, cov_m2 = refine(tab, positions_m, assignment)
        again = assign(inflated_sq(tab, positions_m, cov_m2), g2, tab.group)
        if np.array_equal(again, assignment):
            break
        assignment = again
    else:
        positions_m, cov_m2 = refine(tab, positions_m, assignment)
    return positions_m, cov_m2, assignment
