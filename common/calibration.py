"""DOA-sensor accuracy from checkerboard ground truth (thesis section 6.2): the angle error and its statistics.

Pure numpy, no I/O. The sensor frame is doanet's (REP 103: x forward, y left, z up); the thesis' Kinect
frame K_C has its y axis vertical, which is our z: the "vertical axis" of eq. 6.1 is ``axis`` below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
MAD_TO_SIGMA = 1.482602218505602  # sigma of a Gaussian = this * median absolute deviation


def plane_normal_error(azimuth_rad: ArrayLike, speaker_sensor_m: ArrayLike,
                       axis: ArrayLike = (0.0, 0.0, 1.0)) -> FloatArray:
    """Signed angle error e_phi (rad) between the estimated and the ground-truth DOA planes, eq. 6.1.

    P_est contains the sensor origin K_C, the vertical ``axis`` and the direction at ``azimuth_rad``;
    P_gt contains K_C, ``axis`` and the vector K_C -> CB_SPK (``speaker_sensor_m``, sensor frame).
    Eq. 6.1 gives |e_phi| = arccos(n̂_est · n̂_gt) with n = axis × (in-plane vector); the sign is that of
    (n_gt × n_est) · axis, i.e. positive when the estimate lies counter-clockwise of the truth.

    Parameters
    ----------
    azimuth_rad : array, shape (n,)
        Estimated azimuths phi_i in the sensor frame.
    speaker_sensor_m : array, shape (n, 3)
        The speaker CB_SPK in each sensor frame, metres.
    axis : array, shape (3,)
        The plane's common axis (the array's vertical) in the sensor frame.

    Returns
    -------
    ndarray, shape (n,)
        e_phi in (-pi, pi]; NaN where the speaker lies on ``axis`` (no plane).
    """
    az = np.atleast_1d(np.asarray(azimuth_rad, dtype=float))
    spk = np.atleast_2d(np.asarray(speaker_sensor_m, dtype=float))
    up = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    estimated = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=-1)
    n_est = np.cross(up, estimated)
    n_gt = np.cross(up, spk)
    norm_est = np.linalg.norm(n_est, axis=-1)
    norm_gt = np.linalg.norm(n_gt, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("ij,ij->i", n_est, n_gt) / (norm_est * norm_gt)
        magnitude = np.arccos(np.clip(cos, -1.0, 1.0))
    sign = np.where(np.cross(n_gt, n_est) @ up < 0, -1.0, 1.0)
    return np.where(norm_gt > 1e-12, sign * magnitude, np.nan)


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of signed angle errors (all angles in rad, variances in rad²).

    ``mean_abs_rad`` is the thesis' m_e_phi (mean of |e_phi|), ``mean_square_rad2`` its sigma²_e_phi (the
    variance of a zero-mean error); ``bias_rad`` and ``std_rad`` are the sample mean and standard deviation.
    ``sigma_rad`` is what to configure: the RMS error, i.e. the sigma of eq. 4.1's zero-mean Gaussian, and
    ``sigma_ci95_rad`` its 95 % confidence interval (chi-square, Gaussian errors assumed).
    """

    n: int
    bias_rad: float
    std_rad: float
    mean_abs_rad: float
    mean_square_rad2: float
    robust_sigma_rad: float
    sigma_rad: float
    sigma_ci95_rad: tuple[float, float]


def error_stats(errors_rad: ArrayLike) -> ErrorStats:
    """Summary of signed errors (NaNs dropped); ``ValueError`` when fewer than 2 remain."""
    e = np.asarray(errors_rad, dtype=float).reshape(-1)
    e = e[np.isfinite(e)]
    if e.size < 2:
        raise ValueError(f"need at least 2 angle errors for statistics, got {e.size}")
    mean_square = float(np.mean(e**2))
    sigma = math.sqrt(mean_square)
    # chi-square interval for sigma with n degrees of freedom, Wilson-Hilferty approximation of the quantiles
    n = e.size
    lo_q, hi_q = (n * (1 - 2 / (9 * n) + z * math.sqrt(2 / (9 * n))) ** 3 for z in (-1.959964, 1.959964))
    return ErrorStats(
        n=n, bias_rad=float(np.mean(e)), std_rad=float(np.std(e, ddof=1)), mean_abs_rad=float(np.mean(np.abs(e))),
        mean_square_rad2=mean_square, robust_sigma_rad=float(MAD_TO_SIGMA * np.median(np.abs(e - np.median(e)))),
        sigma_rad=sigma, sigma_ci95_rad=(sigma * math.sqrt(n / hi_q), sigma * math.sqrt(n / lo_q)),
    )


@dataclass(frozen=True)
class AngleClass:
    """Errors of the DOAs whose *estimated* angle falls in one class (thesis fig. 6.6)."""

    center_rad: float
    n: int
    mean_abs_rad: float
    rms_rad: float


def angle_classes(estimated_rad: ArrayLike, errors_rad: ArrayLike, width_rad: float) -> list[AngleClass]:
    """Group errors by estimated angle in classes ``width_rad`` wide centred on multiples of ``width_rad``."""
    if not width_rad > 0:
        raise ValueError(f"angle class width must be > 0 rad, got {width_rad}")
    est = np.asarray(estimated_rad, dtype=float).reshape(-1)
    err = np.asarray(errors_rad, dtype=float).reshape(-1)
    if est.shape != err.shape:
        raise ValueError(f"{est.size} estimated angles but {err.size} errors")
    keep = np.isfinite(est) & np.isfinite(err)
    index = np.rint(est[keep] / width_rad).astype(int)
    out = []
    for k in np.unique(index):
        e = err[keep][index == k]
        out.append(AngleClass(float(k * width_rad), int(e.size), float(np.mean(np.abs(e))),
                              float(np.sqrt(np.mean(e**2)))))
    return out
