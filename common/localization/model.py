"""The Gaussian angular measurement model shared by the likelihood-based estimators.

Everything here is batched: a leading axis B indexes independent problems, N the sensors, M the scalar
angle measurements (M = N in 2-D: azimuths; M = 2N in 3-D: azimuths then elevations) and d the spatial
dimension. A bearing is measured in the world frame; its noise is Gaussian with standard deviation
``sigma_rad`` (eq. 4.1), optionally inflated by the sensor-position uncertainty (see
:func:`effective_sigma`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geometry import wrap_angle as wrap  # the angular difference of eq. 4.4, in (-pi, pi]

FloatArray = NDArray[np.float64]

_TINY_M = 1e-9
# A bearing more than 90 degrees from its prediction points away from the position: behind that sensor.
BEHIND_RAD = 0.5 * np.pi


@dataclass(frozen=True)
class Problem:
    """A batch of bearing-only localization problems.

    Attributes
    ----------
    sensors_m : ndarray, shape (B, N, d)
        World-frame sensor positions.
    measured_rad : ndarray, shape (B, M)
        Azimuths (2-D) or azimuths followed by elevations (3-D), world frame.
    sigma_rad : ndarray, shape (B, M)
        Angular standard deviation of each measurement.
    position_sigma_m : ndarray, shape (B, N), or None
        Per-axis standard deviation of each sensor position.
    """

    sensors_m: FloatArray
    measured_rad: FloatArray
    sigma_rad: FloatArray
    position_sigma_m: FloatArray | None = None

    @property
    def dims(self) -> int:
        return int(self.sensors_m.shape[2])

    def select(self, rows: NDArray[np.intp] | NDArray[np.bool_] | slice) -> Problem:
        """The sub-batch of the given rows."""
        ps = None if self.position_sigma_m is None else self.position_sigma_m[rows]
        return Problem(self.sensors_m[rows], self.measured_rad[rows], self.sigma_rad[rows], ps)


def last_axis_pair(a: FloatArray, b: FloatArray) -> FloatArray:
    """``np.stack([a, b], axis=-1)`` for two arrays of one shape: the same array, at a fraction of
    ``np.stack``'s per-call cost (it runs several times per solver iteration on arrays of a few elements)."""
    out = np.empty((*a.shape, 2))
    out[..., 0], out[..., 1] = a, b
    return out


def _offsets(problem: Problem, r_m: FloatArray) -> FloatArray:
    return np.asarray(r_m[:, None, :] - problem.sensors_m, dtype=np.float64)


def predict(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Noise-free measurements at candidate positions ``r_m`` (B, d): (B, M), eq. 4.2 (and its 3-D form)."""
    d = _offsets(problem, r_m)
    az = np.arctan2(d[..., 1], d[..., 0])
    if problem.dims == 2:
        return az
    el = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    return np.concatenate([az, el], axis=1)


def residuals(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Wrapped residuals measured - predicted, shape (B, M), each in [-pi, pi)."""
    return wrap(problem.measured_rad - predict(problem, r_m))


def jacobian(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Derivative of :func:`predict` with respect to the source position, shape (B, M, d), rad/m."""
    d = _offsets(problem, r_m)
    h2 = np.maximum(d[..., 0] ** 2 + d[..., 1] ** 2, _TINY_M**2)
    if problem.dims == 2:
        return last_axis_pair(-d[..., 1] / h2, d[..., 0] / h2)
    zero = np.zeros_like(h2)
    j_az = np.stack([-d[..., 1] / h2, d[..., 0] / h2, zero], axis=-1)
    r2 = h2 + d[..., 2] ** 2
    h = np.sqrt(h2)
    j_el = np.stack([-d[..., 0] * d[..., 2] / (r2 * h), -d[..., 1] * d[..., 2] / (r2 * h), h / r2], axis=-1)
    return np.concatenate([j_az, j_el], axis=1)


def sensors_behind(problem: Problem, res: FloatArray) -> NDArray[np.bool_]:
    """(B, N) mask of the sensors the position lies behind, from its :func:`residuals` (B, M): the
    azimuth residual exceeds :data:`BEHIND_RAD`."""
    return np.asarray(np.abs(res[:, : problem.sensors_m.shape[1]]) > BEHIND_RAD)


def effective_sigma(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Angular sigma including the sensor-position uncertainty, shape (B, M).

    A sensor displaced by a per-axis Gaussian error of ``position_sigma_m`` moves the bearing to a source at
    range rho by about position_sigma_m / rho (perpendicular component), so the effective variance is
    sigma^2 + (position_sigma_m / rho)^2; rho is the horizontal range for azimuths, the full range for
    elevations.
    """
    if problem.position_sigma_m is None:
        return problem.sigma_rad
    d = _offsets(problem, r_m)
    h2 = np.maximum(d[..., 0] ** 2 + d[..., 1] ** 2, _TINY_M**2)
    rho2 = h2 if problem.dims == 2 else np.concatenate([h2, h2 + d[..., 2] ** 2], axis=1)
    ps = problem.position_sigma_m if problem.dims == 2 else np.tile(problem.position_sigma_m, 2)
    return np.sqrt(problem.sigma_rad**2 + ps**2 / rho2)


def chi2(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Negative log-likelihood times two (up to a constant): sum of (residual / sigma)^2, shape (B,)."""
    z = residuals(problem, r_m) / effective_sigma(problem, r_m)
    return np.asarray(np.sum(z * z, axis=1), dtype=np.float64)


# Local linearisation at one position: residuals (B, M), weights 1/sigma_eff^2 (B, M), Jacobian (B, M, d).
Linearisation = tuple[FloatArray, FloatArray, FloatArray]


def linearise(problem: Problem, r_m: FloatArray) -> Linearisation:
    """Residuals, weights and Jacobian at positions ``r_m`` (B, d) in one pass (see :data:`Linearisation`)."""
    if problem.dims != 2:
        return residuals(problem, r_m), 1.0 / effective_sigma(problem, r_m) ** 2, jacobian(problem, r_m)
    # Written out for 2-D, sharing the offsets: this runs at every solver iteration of every estimate.
    dx = r_m[:, 0:1] - problem.sensors_m[:, :, 0]
    dy = r_m[:, 1:2] - problem.sensors_m[:, :, 1]
    h2 = np.maximum(dx * dx + dy * dy, _TINY_M**2)
    res = wrap(problem.measured_rad - np.arctan2(dy, dx))
    var = problem.sigma_rad**2
    if problem.position_sigma_m is not None:
        var = var + problem.position_sigma_m**2 / h2
    return res, 1.0 / var, last_axis_pair(-dy / h2, dx / h2)


def information_from(lin: Linearisation) -> FloatArray:
    """Fisher information J^T W J (B, d, d) of a :data:`Linearisation`."""
    _, w, jac = lin
    return np.asarray(np.matmul((jac * w[..., None]).transpose(0, 2, 1), jac), dtype=np.float64)


def covariance_from(info: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Inverse (B, d, d) of Fisher matrices, NaN where singular, and their eigenvalues (B, d), ascending."""
    if info.shape[1] == 2:
        return _covariance_2d(info)
    eig = np.asarray(np.linalg.eigvalsh(info), dtype=np.float64)
    good = np.isfinite(eig).all(axis=1) & (eig[:, 0] > 1e-12 * np.maximum(eig[:, -1], 1e-300))
    out = np.full_like(info, np.nan)
    if good.all():
        out = np.asarray(np.linalg.inv(info), dtype=np.float64)
    elif good.any():
        out[good] = np.linalg.inv(info[good])
    return out, eig


def _covariance_2d(info: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`covariance_from` for 2x2 matrices in closed form (the same to rounding; LAPACK's per-call cost
    is most of it for a single estimate)."""
    a, b, c = info[:, 0, 0], info[:, 0, 1], info[:, 1, 1]
    mid, rad = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    eig = last_axis_pair(mid - rad, mid + rad)
    good = np.isfinite(eig).all(axis=1) & (eig[:, 0] > 1e-12 * np.maximum(eig[:, 1], 1e-300))
    det = np.where(good, a * c - b * b, np.nan)
    out = np.empty(info.shape)
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c / det, -b / det, -b / det, a / det
    return out, eig


def fisher_information(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Fisher information of the Gaussian angular model at ``r_m``, shape (B, d, d), 1/m^2.

    F = sum_i g_i g_i^T / sigma_i^2, with g_i the gradient of measurement i (azimuth, and elevation in
    3-D). Its inverse is the bearing-only Cramér–Rao bound. With a position sigma the effective sigma is
    used and its dependence on r is not differentiated (the usual quasi-likelihood approximation).
    """
    return information_from(linearise(problem, r_m))


def crb_covariance(problem: Problem, r_m: FloatArray) -> FloatArray:
    """Inverse Fisher information, shape (B, d, d), m^2; NaN where the information is singular."""
    return covariance_from(fisher_information(problem, r_m))[0]
