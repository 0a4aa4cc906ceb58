"""WLS-DOA: the closed-form weighted least-squares intersection of bearing lines (section 3.3)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..geometry import direction_from_angles
from .model import FloatArray, Problem, last_axis_pair

# Relative smallest eigenvalue of the normal matrix below which the lines are taken as parallel.
PARALLEL_TOL = 1e-10


def directions(problem: Problem) -> FloatArray:
    """Unit bearing vectors k_i of eq. 3.3, shape (B, N, d), from the measured azimuth (and elevation)."""
    n = problem.sensors_m.shape[1]
    az = problem.measured_rad[:, :n]
    if problem.dims == 2:
        return last_axis_pair(np.cos(az), np.sin(az))
    return direction_from_angles(az, problem.measured_rad[:, n:])


def sensor_weights(problem: Problem) -> FloatArray:
    """Default WLS weights w_i = 1 / sigma_i^2 (azimuth sigma), shape (B, N)."""
    n = problem.sensors_m.shape[1]
    return np.asarray(1.0 / problem.sigma_rad[:, :n] ** 2, dtype=np.float64)


def wls_solve(
    sensors_m: FloatArray, k: FloatArray, w: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Eq. 3.10: r = [sum(w) I - K^T W K]^-1 sum_i w_i (I - k_i k_i^T) s_i.

    Parameters
    ----------
    sensors_m : ndarray, shape (B, N, d)
        Sensor positions s_i.
    k : ndarray, shape (B, N, d)
        Unit bearing vectors.
    w : ndarray, shape (B, N)
        Non-negative weights (zero drops a line).

    Returns
    -------
    r_m : ndarray, shape (B, d)
        Point closest to all lines in the weighted squared-distance sense; NaN where singular.
    singular : ndarray of bool, shape (B,)
        True where the lines are (numerically) parallel, so the point is not determined.
    """
    if sensors_m.shape[2] == 2:
        return _wls_2d(sensors_m, k, w)
    d = sensors_m.shape[2]
    proj = np.eye(d) - k[..., :, None] * k[..., None, :]
    a = np.einsum("bn,bnij->bij", w, proj)
    b = np.einsum("bn,bnij,bnj->bi", w, proj, sensors_m)
    eig = np.linalg.eigvalsh(a)
    singular = ~(eig[:, 0] > PARALLEL_TOL * np.maximum(eig[:, -1], 1e-300))
    a_safe = np.where(singular[:, None, None], np.eye(d), a)
    r = np.linalg.solve(a_safe, b[..., None])[..., 0]
    r[singular] = np.nan
    return r, singular


def _wls_2d(s: FloatArray, k: FloatArray, w: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    # Eq. 3.10 with the 2x2 normal matrix written out (the common, latency-critical case).
    kx, ky, sx, sy = k[..., 0], k[..., 1], s[..., 0], s[..., 1]
    pxx, pxy, pyy = 1.0 - kx * kx, -kx * ky, 1.0 - ky * ky
    a, b, c = (w * pxx).sum(axis=1), (w * pxy).sum(axis=1), (w * pyy).sum(axis=1)
    u = (w * (pxx * sx + pxy * sy)).sum(axis=1)
    v = (w * (pxy * sx + pyy * sy)).sum(axis=1)
    det = a * c - b * b
    singular = ~(det > PARALLEL_TOL * (a + c) ** 2)
    det = np.where(singular, np.nan, det)
    return last_axis_pair((c * u - b * v) / det, (a * v - b * u) / det), singular


def wls(problem: Problem, weights: FloatArray | None = None) -> tuple[FloatArray, NDArray[np.bool_]]:
    """WLS-DOA estimate of a batch (eq. 3.10); see :func:`wls_solve` for the returned arrays."""
    w = sensor_weights(problem) if weights is None else weights
    return wls_solve(problem.sensors_m, directions(problem), w)


def line_distances(sensors_m: FloatArray, k: FloatArray, r_m: FloatArray) -> FloatArray:
    """Distance d_i of eq. 3.6 from ``r_m`` (B, d) to each bearing line, shape (B, N), metres."""
    off = r_m[:, None, :] - sensors_m
    along = np.sum(off * k, axis=-1, keepdims=True)
    return np.asarray(np.linalg.norm(off - along * k, axis=-1), dtype=np.float64)
