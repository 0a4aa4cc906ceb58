"""Constant-velocity filter updated from bearings: prediction, and an iterated EKF update in bearing space.

The state is (position (d,), velocity (d,)) in m and m/s. The bearings a track claimed in one scan (one per
sensor, any number of sensors) are stacked into one measurement vector and the update is iterated
(Gauss-Newton on the prior and the bearings) because the bearing function bends strongly near a sensor.
"""

from __future__ import annotations

import numpy as np

from doanet.services.fusion.bearing_model import bearing_noise, predict_bearings, residual
from doanet.services.fusion.observations import FloatArray


def transition(dims: int, dt_s: float, accel_sigma_m_s2: float) -> tuple[FloatArray, FloatArray]:
    """Constant-velocity transition F (2d, 2d) and white-acceleration process noise Q over ``dt_s``."""
    dt = max(0.0, dt_s)
    f = np.eye(2 * dims)
    f[:dims, dims:] = dt * np.eye(dims)
    q1 = accel_sigma_m_s2**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return f, np.asarray(np.kron(q1, np.eye(dims)), dtype=float)


def iterated_update(x: FloatArray, p: FloatArray, measured_rad: FloatArray, sensors_m: FloatArray,
                    sigma_rad: FloatArray, position_sigma_m: FloatArray, iterations: int = 3,
                    weight: FloatArray | None = None,
                    extra_var_rad2: FloatArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Iterated EKF update of state ``x`` (2d,), covariance ``p`` from K bearings.

    Parameters
    ----------
    measured_rad : (K, m) world azimuth (and elevation in 3-D) of each claimed bearing.
    sensors_m : (K, 3) the sensors' positions; sigma_rad, position_sigma_m : (K,).
    weight : (K,) probability that each bearing is the track's (JPDA, ``weights``): the noise is divided by
        it, so a doubtful bearing counts for less. extra_var_rad2 : (K, m) spread of the bearings it combines.

    Returns
    -------
    x, p : the posterior state and covariance.
    residual_rad : (K, m) measured minus predicted bearings at the posterior.
    """
    d = x.shape[0] // 2
    k, m = measured_rad.shape
    scale = np.ones(k * m) if weight is None else np.repeat(np.maximum(weight, 1e-6), m)
    extra = np.zeros(k * m) if extra_var_rad2 is None else extra_var_rad2.reshape(-1)
    xi = x.copy()
    h = np.zeros((k * m, 2 * d))
    r_diag = np.ones(k * m)
    gain = np.zeros((2 * d, k * m))
    eye = np.eye(2 * d)
    for _ in range(max(1, iterations)):
        z_hat, jac, rng = predict_bearings(xi[None, :d], sensors_m)
        h[:, :d] = jac[0].reshape(k * m, d)
        r_diag = (np.repeat(bearing_noise(sigma_rad, position_sigma_m, rng)[0], m) + extra) / scale
        # R is diagonal, so the gain P H' (H P H' + R)^-1 is (I + P H' R^-1 H)^-1 P H' R^-1: a (2d, 2d)
        # solve instead of a (Km, Km) one, linear in the bearings (hundreds of sensors per site).
        pht_rinv = (p @ h.T) / r_diag
        gain = np.linalg.solve(eye + pht_rinv @ h, pht_rinv)
        innovation = residual(measured_rad, z_hat[0]).reshape(-1) - h @ (x - xi)
        xi = x + gain @ innovation
    joseph = eye - gain @ h
    p_post = joseph @ p @ joseph.T + (gain * r_diag) @ gain.T
    z_post, _, _ = predict_bearings(xi[None, :d], sensors_m)
    return xi, 0.5 * (p_post + p_post.T), residual(measured_rad, z_post[0])


def iterated_updates(x: FloatArray, p: FloatArray, measured_rad: FloatArray, sensor_m: FloatArray, sigma_rad: float,
                     position_sigma_m: float, iterations: int, weight: FloatArray,
                     extra_var_rad2: FloatArray) -> tuple[FloatArray, FloatArray]:
    """B iterated EKF updates, each of a prior ``x[b]``, ``p[b]`` from one bearing, all from one sensor.

    The arithmetic of ``iterated_update`` with K = 1, stacked over the B updates (every track's combined
    bearing and PDA hypotheses at a sensor), so one sensor's updates cost one call instead of one each.

    Parameters
    ----------
    x : (B, 2d); p : (B, 2d, 2d); measured_rad : (B, m) world azimuth (and elevation); sensor_m : (3,);
    weight : (B,) as ``iterated_update``'s; extra_var_rad2 : (B, m).

    Returns
    -------
    x, p : (B, 2d) and (B, 2d, 2d), the posteriors.
    """
    d = x.shape[1] // 2
    b, m = measured_rad.shape
    scale = np.repeat(np.maximum(weight, 1e-6), m).reshape(b, m)
    xi = x.copy()
    h = np.zeros((b, m, 2 * d))
    r_diag = np.ones((b, m))
    gain = np.zeros((b, 2 * d, m))
    eye = np.eye(2 * d)
    sigma, pos_sigma = np.array([sigma_rad]), np.array([position_sigma_m])
    for _ in range(max(1, iterations)):
        z_hat, jac, rng = predict_bearings(xi[:, :d], sensor_m[None, :])
        h[:, :, :d] = jac[:, 0]
        r_diag = (bearing_noise(sigma, pos_sigma, rng) + extra_var_rad2) / scale  # (B, 1) noise, per angle
        pht_rinv = (p @ h.transpose(0, 2, 1)) / r_diag[:, None, :]
        # One angle (2-D): (I + a h)^-1 a = a / (1 + h a) for the column a, no (2d, 2d) solve per update.
        gain = pht_rinv / (1.0 + h @ pht_rinv) if m == 1 else np.linalg.solve(eye + pht_rinv @ h, pht_rinv)
        innovation = residual(measured_rad, z_hat[:, 0]) - np.einsum("bmj,bj->bm", h, x - xi)
        xi = x + np.einsum("bjm,bm->bj", gain, innovation)
    joseph = eye - gain @ h
    p_post = joseph @ p @ joseph.transpose(0, 2, 1) + (gain * r_diag[:, None, :]) @ gain.transpose(0, 2, 1)
    return xi, 0.5 * (p_post + p_post.transpose(0, 2, 1))
