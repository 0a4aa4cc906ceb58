"""Scoring many candidate source points against every detection, one detection slot at a time.

The associator scores C ~ 10^3 candidates against N x M detections. Laid out as M contiguous (C, N) planes,
every operation runs over one contiguous plane and the per-sensor minimum over detections is a running
minimum over M planes, which numpy does several times faster than a reduction over a short strided axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .detections import DetectionTable
from .model import FloatArray


def plane_residuals(tab: DetectionTable, points_m: FloatArray) -> FloatArray:
    """Squared normalised angular distance (M, C, N) of every detection at each candidate; inf if padded.

    The distance is the chord |e^jX - e^jY| of Griffin's eq. 3.15 over the variance (sensor-position term
    included): equal to the angle to within 1% up to 14 degrees and monotone beyond, which is all gating and
    scoring need, and it costs no transcendental function. Computed plane by plane.

    Parameters
    ----------
    points_m : ndarray, shape (C, d)
        Candidate source positions, metres.
    """
    off = points_m[:, None, :] - tab.positions_m[None]  # (C, N, d)
    h2 = np.maximum(off[..., 0] ** 2 + off[..., 1] ** 2, 1e-18)
    h = np.sqrt(h2)
    ux, uy = off[..., 0] / h, off[..., 1] / h
    inv = 1.0 / (tab.sigma_rad**2 + (0.0 if tab.position_sigma_m is None else tab.position_sigma_m**2 / h2))
    ca, sa = np.cos(tab.azimuth_rad).T, np.sin(tab.azimuth_rad).T  # (M, N)
    if tab.elevation_rad is not None:
        rho2 = h2 + off[..., 2] ** 2
        rho = np.sqrt(rho2)
        uh, uz = h / rho, off[..., 2] / rho
        esig = tab.sigma_rad if tab.elevation_sigma_rad is None else tab.elevation_sigma_rad
        einv = 1.0 / (esig**2 + (0.0 if tab.position_sigma_m is None else tab.position_sigma_m**2 / rho2))
        ce, se = np.cos(tab.elevation_rad).T, np.sin(tab.elevation_rad).T
    m = tab.azimuth_rad.shape[1]
    z2 = np.empty((m, *h.shape))
    for j in range(m):
        z2[j] = (2.0 - 2.0 * (ca[j] * ux + sa[j] * uy)) * inv
        if tab.elevation_rad is not None:
            z2[j] += (2.0 - 2.0 * (ce[j] * uh + se[j] * uz)) * einv
        z2[j][:, ~tab.valid[:, j]] = np.inf
    return z2


def plane_minimum(z2: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """Minimum over detections and its index, each (C, N), of residuals ``z2`` (M, C, N)."""
    best = z2[0].copy()
    arg = np.zeros(best.shape, dtype=np.intp)
    for j in range(1, len(z2)):
        better = z2[j] < best
        np.copyto(best, z2[j], where=better)
        arg[better] = j
    return best, arg
