"""Turning a raw position into an :class:`Estimate`: covariance, residuals and the sanity checks."""

from __future__ import annotations

import numpy as np

from .boundary import boundary_covariance, settle
from .estimate import Estimate, failed
from .model import BEHIND_RAD, FloatArray, Problem


def finish(
    problem: Problem, r_m: FloatArray, method: str, *, max_range_m: float, converged: bool = True,
    refuse_vague: bool = False,
) -> Estimate:
    """Estimate for the batch-of-one ``problem`` at position ``r_m`` (d,), with ok/reason filled in.

    An estimate on a sensor (the likelihood's supremum at the edge of its domain, see :mod:`.boundary`) is
    put exactly on it and judged by the other sensors' bearings.
    ``ok`` is False (with the best-effort position kept) when the Fisher information is singular, when a
    residual exceeds 90 degrees (the point is behind a sensor), or when the solver did not converge.
    The position is NaN when none was found or it lies more than ``max_range_m`` from the sensor centroid.

    A vague estimate (1-sigma along the worst direction beyond the mean sensor range: short baselines,
    near-parallel bearings) is still what the bearings say, so ``localize`` returns it with ok=True and its
    covariance, as ``localize_batch`` does. The multi-source search passes ``refuse_vague``: among many
    bearings such a candidate is no evidence of a source.
    """
    n, d = problem.sensors_m.shape[1:]
    if not np.isfinite(r_m).all():
        return failed(d, n, method, "no solution: bearings are parallel or do not intersect")
    far = float(np.sqrt(((r_m - problem.sensors_m[0].sum(axis=0) / n) ** 2).sum()))
    if far > max_range_m:
        why = f"estimate {far:.3g} m from the sensors exceeds max_range_m={max_range_m:g} (near-parallel bearings)"
        return failed(d, n, method, why)
    settled, k, lin = settle(problem, r_m[None, :])
    r_m = settled[0]
    ranges = np.sqrt(((problem.sensors_m[0] - r_m) ** 2).sum(axis=1))
    res = lin[0][0]
    cov, eig = boundary_covariance(problem, k, lin)
    reason = _reason(ranges, res[:n], cov[0], eig[0], converged, refuse_vague)
    return Estimate(
        position_m=r_m,
        covariance_m2=cov[0],
        ok=reason == "",
        reason=reason,
        method=method,
        residual_rms_rad=float(np.sqrt((res * res).sum() / len(res))),
        n_sensors=n,
        chi2=float(res * res @ lin[1][0]),
    )


def _reason(ranges: FloatArray, az_res: FloatArray, cov: FloatArray, info_eig: FloatArray, converged: bool,
            refuse_vague: bool) -> str:
    if not np.isfinite(cov[0, 0]):
        return "unobservable: Fisher information is singular (parallel bearings or source on a baseline)"
    behind = np.flatnonzero(np.abs(az_res) > BEHIND_RAD)
    if behind.size:
        return f"estimate lies behind sensor(s) {behind.tolist()}: bearings point away from it"
    worst_sd = float(1.0 / np.sqrt(info_eig[0]))
    mean_range = float(ranges.sum() / len(ranges))
    if refuse_vague and worst_sd > mean_range:
        return f"poorly constrained: 1-sigma uncertainty {worst_sd:.3g} m exceeds mean range {mean_range:.3g} m"
    if not converged:
        return "solver did not converge"
    return ""
