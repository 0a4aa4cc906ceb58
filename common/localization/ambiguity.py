"""Front-back ambiguity of linear arrays: keep, per sensor, the mirror hypothesis that fits.

A linear array lies along its sensor frame's y axis and cannot tell azimuth a from pi - a (section 6.1,
Figure 6.2). In the world frame, with sensor yaw psi, the mirror of bearing b is 2 psi + pi - b. Instead of
the thesis' restriction to the front half-plane, both hypotheses are kept and the jointly most likely set
is chosen: exhaustively (ML on all 2^K combinations of the K ambiguous sensors) for small K, by the
consensus associator (each ambiguous sensor offering two detections, at most one used) beyond that.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .associate import associate
from .detections import DetectionTable
from .ml import ml
from .model import FloatArray, Problem, chi2, residuals, sensors_behind, wrap

# Up to this many ambiguous sensors all 2^K hypotheses are solved.
EXHAUSTIVE_MAX = 8
_BEHIND_PENALTY = 1e6


def mirror_azimuth(azimuth_rad: FloatArray, sensor_yaw_rad: FloatArray) -> FloatArray:
    """World-frame mirror 2 psi + pi - b of bearings b for sensors of yaw psi (same shapes), radians."""
    return wrap(2.0 * sensor_yaw_rad + np.pi - azimuth_rad)


def _with_mirrors(problem: Problem, mirrored: NDArray[np.bool_], mirror_az: FloatArray) -> Problem:
    """Batch (H, ...) of ``problem`` (B = 1) with the azimuths of ``mirrored`` (H, N) rows replaced."""
    n = problem.sensors_m.shape[1]
    h = len(mirrored)
    meas = np.repeat(problem.measured_rad, h, axis=0)
    meas[:, :n] = np.where(mirrored, mirror_az[None, :], meas[:, :n])
    ps = None if problem.position_sigma_m is None else np.repeat(problem.position_sigma_m, h, axis=0)
    return Problem(np.repeat(problem.sensors_m, h, axis=0), meas, np.repeat(problem.sigma_rad, h, axis=0), ps)


def _exhaustive(problem: Problem, ambiguous: NDArray[np.bool_], mirror_az: FloatArray) -> NDArray[np.bool_]:
    n, k = len(ambiguous), int(ambiguous.sum())
    bits = (np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1
    hyp = np.zeros((2**k, n), dtype=bool)
    hyp[:, np.flatnonzero(ambiguous)] = bits.astype(bool)
    batch = _with_mirrors(problem, hyp, mirror_az)
    r, _ = ml(batch)
    finite = np.isfinite(r).all(axis=1)
    r0 = np.nan_to_num(r)
    behind = sensors_behind(batch, residuals(batch, r0)).any(axis=1)
    score = np.where(finite, chi2(batch, r0) + _BEHIND_PENALTY * behind, np.inf)
    return hyp[int(np.argmin(score))]


def _consensus(problem: Problem, ambiguous: NDArray[np.bool_], mirror_az: FloatArray) -> NDArray[np.bool_]:
    n = len(ambiguous)
    az = np.stack([problem.measured_rad[0, :n], mirror_az], axis=1)
    valid = np.stack([np.ones(n, dtype=bool), ambiguous], axis=1)
    el = None
    if problem.dims == 3:
        el = np.repeat(problem.measured_rad[0, n:, None], 2, axis=1)
    sig = problem.sigma_rad[0, :n]
    esig = None if problem.dims == 2 else problem.sigma_rad[0, n:]
    ps = None if problem.position_sigma_m is None else problem.position_sigma_m[0]
    tab = DetectionTable(problem.sensors_m[0], az, el, valid, sig, esig, ps)
    _, assignment = associate(tab, n_sources=1, min_sensors=2, partners=None)
    if len(assignment) == 0:
        return np.zeros(n, dtype=bool)
    return np.asarray(assignment[0] == 1)


def resolve_front_back(
    problem: Problem, ambiguous: NDArray[np.bool_], sensor_yaw_rad: FloatArray
) -> NDArray[np.bool_]:
    """Which ambiguous sensors' mirror bearing to use, shape (N,), for a batch-of-one ``problem``."""
    if not ambiguous.any():
        return np.zeros(len(ambiguous), dtype=bool)
    n = len(ambiguous)
    mirror_az = mirror_azimuth(problem.measured_rad[0, :n], sensor_yaw_rad)
    if ambiguous.sum() <= EXHAUSTIVE_MAX:
        return _exhaustive(problem, ambiguous, mirror_az)
    return _consensus(problem, ambiguous, mirror_az)


def apply_mirrors(problem: Problem, mirrored: NDArray[np.bool_], sensor_yaw_rad: FloatArray) -> Problem:
    """``problem`` with the chosen mirror bearings substituted."""
    n = len(mirrored)
    return _with_mirrors(problem, mirrored[None, :], mirror_azimuth(problem.measured_rad[0, :n], sensor_yaw_rad))
