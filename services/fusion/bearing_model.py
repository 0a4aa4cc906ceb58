"""The bearing measurement function of a track: where a sensor should hear it, and how sure that is.

A track's position ``p`` seen from a sensor at ``s`` gives the world azimuth ``atan2(py - sy, px - sx)``
(and in 3-D the elevation ``atan2(pz - sz, |p_xy - s_xy|)``). The filter needs that prediction, its Jacobian
with respect to the position, and the measurement noise: the sensor's bearing sigma plus its position sigma
seen at the track's range. Pure numpy, vectorised over tracks and sensors.
"""

from __future__ import annotations

import numpy as np

from doanet.common.geometry import wrap_angle
from doanet.services.fusion.observations import FloatArray

MIN_RANGE_M = 0.05  # closer than this the bearing is meaningless; keeps the Jacobian finite


def predict_bearings(points_m: FloatArray, sensors_m: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Predicted world bearings of points from sensors, with Jacobians.

    Parameters
    ----------
    points_m : (T, d) track positions, metres (d = 2: azimuth only; d = 3: azimuth and elevation).
    sensors_m : (N, 3) sensor positions, metres.

    Returns
    -------
    angles_rad : (T, N, m) azimuth (and elevation): m = d - 1.
    jacobian : (T, N, m, d) derivative of the angles with respect to the position, rad/m.
    range_m : (T, N) distance (horizontal in 2-D), at least ``MIN_RANGE_M``.
    """
    d = points_m.shape[1]
    rel = points_m[:, None, :] - sensors_m[None, :, :d]
    dx, dy = rel[..., 0], rel[..., 1]
    rho2 = np.maximum(dx * dx + dy * dy, MIN_RANGE_M**2)
    m = d - 1
    angles = np.empty((*dx.shape, m))
    jac = np.zeros((*dx.shape, m, d))  # filled in place: the filter makes many small calls, np.stack adds to each
    angles[..., 0] = np.arctan2(dy, dx)
    jac[..., 0, 0] = -dy / rho2
    jac[..., 0, 1] = dx / rho2
    if d == 2:
        return angles, jac, np.sqrt(rho2)
    dz = rel[..., 2]
    rho = np.sqrt(rho2)
    r2 = rho2 + dz * dz
    angles[..., 1] = np.arctan2(dz, rho)
    jac[..., 1, 0] = -dx * dz / (rho * r2)
    jac[..., 1, 1] = -dy * dz / (rho * r2)
    jac[..., 1, 2] = rho / r2
    return angles, jac, np.sqrt(r2)


def bearing_noise(sigma_rad: FloatArray, position_sigma_m: FloatArray, range_m: FloatArray) -> FloatArray:
    """Bearing variance (rad^2) per (track, sensor): the sensor's sigma and its position sigma at that range.

    sigma_rad, position_sigma_m : (N,); range_m : (T, N). Returns (T, N).
    """
    return np.asarray(sigma_rad[None, :] ** 2 + (position_sigma_m[None, :] / range_m) ** 2, dtype=float)


def residual(measured_rad: FloatArray, predicted_rad: FloatArray) -> FloatArray:
    """Measured minus predicted angles (..., m); azimuths wrapped to (-pi, pi], elevations as they are."""
    r = np.asarray(measured_rad - predicted_rad, dtype=float)
    r[..., 0] = wrap_angle(r[..., 0])
    return r
