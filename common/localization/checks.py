"""Turning a raw position into an :class:`Estimate`: covariance, residuals and the sanity checks."""

from __future__ import annotations

import numpy as np

from .estimate import Estimate, failed
from .model import FloatArray, Problem, crb_covariance, effective_sigma, residuals

# A residual beyond this means the estimate is behind that sensor (the bearing points away from it).
BEHIND_RAD = 0.5 * np.pi
# Closer than this to a sensor, its bearing is undefined: the solver has fallen onto the sensor.
ON_SENSOR_M = 1e-6


def finish(
    problem: Problem, r_m: FloatArray, method: str, *, max_range_m: float, converged: bool = True
) -> Estimate:
    """Estimate for the batch-of-one ``problem`` at position ``r_m`` (d,), with ok/reason filled in.

    ``ok`` is False (with the best-effort position kept) when the Fisher information is singular, when a
    residual exceeds 90 degrees (the point is behind a sensor), when the 1-sigma uncertainty along the worst
    direction exceeds the mean sensor range (nothing is really known), or when the solver did not converge.
    The position is NaN when none was found or it lies more than ``max_range_m`` from the sensor centroid.
    """
    n, d = problem.sensors_m.shape[1:]
    if not np.all(np.isfinite(r_m)):
        return failed(d, n, method, "no solution: bearings are parallel or do not intersect")
    centre = problem.sensors_m[0].mean(axis=0)
    far = float(np.linalg.norm(r_m - centre))
    if far > max_range_m:
        why = f"estimate {far:.3g} m from the sensors exceeds max_range_m={max_range_m:g} (near-parallel bearings)"
        return failed(d, n, method, why)
    r = r_m[None, :]
    res = residuals(problem, r)[0]
    z = res / effective_sigma(problem, r)[0]
    cov = crb_covariance(problem, r)[0]
    reason = _reason(problem, r_m, res, cov, converged)
    return Estimate(
        position_m=r_m,
        covariance_m2=cov,
        ok=reason == "",
        reason=reason,
        method=method,
        residual_rms_rad=float(np.sqrt(np.mean(res * res))),
        n_sensors=n,
        chi2=float(np.sum(z * z)),
    )


def _reason(problem: Problem, r_m: FloatArray, res: FloatArray, cov: FloatArray, converged: bool) -> str:
    n = problem.sensors_m.shape[1]
    ranges = np.linalg.norm(problem.sensors_m[0] - r_m, axis=1)
    if np.min(ranges) < ON_SENSOR_M:
        return f"estimate collapsed onto sensor {int(np.argmin(ranges))}: bearings are inconsistent"
    if not np.all(np.isfinite(cov)):
        return "unobservable: Fisher information is singular (parallel bearings or source on a baseline)"
    behind = np.flatnonzero(np.abs(res[:n]) > BEHIND_RAD)
    if behind.size:
        return f"estimate lies behind sensor(s) {behind.tolist()}: bearings point away from it"
    worst_sd = float(np.sqrt(np.linalg.eigvalsh(cov)[-1]))
    mean_range = float(np.mean(ranges))
    if worst_sd > mean_range:
        return f"poorly constrained: 1-sigma uncertainty {worst_sd:.3g} m exceeds mean range {mean_range:.3g} m"
    if not converged:
        return "solver did not converge"
    return ""
