"""A source at a sensor: where the Gaussian angular likelihood has its supremum on the edge of its domain.

Along sensor k's own measured ray r = s_k + t u_k (t > 0) the residual of k is zero, so the likelihood
there is that of the other sensors alone. When the others' best point along that ray lies behind the
sensor (a source centimetres to a metre from sensor k, whose noisy bearings place it slightly "behind"),
the likelihood grows all the way to t = 0: its supremum is at the sensor itself. That is the maximum
likelihood answer, not an inconsistency; at the sensor k's bearing carries no information on the position
(its Jacobian vanishes), the others' do. These helpers recognise such an estimate, put it exactly on the
sensor, and give it a covariance: along k's ray the others' likelihood restricted to the ray's half-line,
across it the Cramér–Rao bound near the sensor (see :func:`boundary_covariance`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import erfcx

from .model import FloatArray, Linearisation, Problem, covariance_from, information_from, linearise, wrap
from .wls import directions

IntArray = NDArray[np.intp]

# Closer than this to a sensor (far inside any microphone array) an estimate is the sensor's own position.
ON_SENSOR_M = 1e-3


def on_sensor(problem: Problem, r_m: FloatArray) -> IntArray:
    """Index of the sensor within ``ON_SENSOR_M`` of each position (B, d), -1 where none, shape (B,)."""
    r = r_m if np.isfinite(r_m).all() else np.nan_to_num(r_m, nan=np.inf)
    dist = np.sqrt(((r[:, None, :] - problem.sensors_m) ** 2).sum(axis=-1))
    k = np.argmin(dist, axis=1)
    near = dist[np.arange(len(k)), k] < ON_SENSOR_M
    return np.where(near, k, -1).astype(np.intp)


def sensor_columns(problem: Problem, k: IntArray) -> NDArray[np.bool_]:
    """(B, M) mask of sensor k's measurements (its azimuth, and elevation in 3-D); all False where k < 0."""
    n = problem.sensors_m.shape[1]
    cols = np.arange(problem.measured_rad.shape[1]) % n
    return np.asarray((cols[None, :] == k[:, None]) & (k[:, None] >= 0), dtype=bool)


def snap(problem: Problem, r_m: FloatArray, k: IntArray) -> FloatArray:
    """Positions (B, d) with the rows that lie on a sensor moved exactly onto it."""
    rows = np.flatnonzero(k >= 0)
    out = r_m.copy()
    out[rows] = problem.sensors_m[rows, k[rows]]
    return out


def boundary_linearisation(problem: Problem, r_m: FloatArray, k: IntArray) -> Linearisation:
    """:func:`linearise` at ``r_m`` (B, d), with the residual of the sensor each row sits on set to zero.

    At a sensor the limit along its own ray is the supremum, and there its residual is zero; its Jacobian at
    the sensor is zero already (the model clamps the range), so the information is the others'.
    """
    res, w, jac = linearise(problem, r_m)
    mask = sensor_columns(problem, k)
    return np.where(mask, 0.0, res), w, np.where(mask[..., None], 0.0, jac)


def boundary_covariance(problem: Problem, k: IntArray, lin: Linearisation) -> tuple[FloatArray, FloatArray]:
    """Covariance (B, d, d) and information eigenvalues (B, d, ascending) for estimates on sensor k.

    ``lin`` is the :func:`boundary_linearisation` at the estimates; rows with k < 0 get the inverse of its
    information. On a sensor the others' likelihood along k's ray t >= 0 (unit vector u) is, to second
    order, Gaussian with mean t* = u.g / a and standard deviation rho = a^-1/2 (a = u^T I u, g = J^T W res),
    with t* <= 0 (else the fit would lie on the ray, not on the sensor). Restricted to t >= 0, the mean
    square distance of the source from the sensor along u is m2 = rho^2 (1 + alpha^2 - alpha lambda),
    alpha = -t*/rho, lambda the inverse Mills ratio. The bound at p = s_k + sqrt(m2) u (where it is finite)
    gives the shape; its variance along u is set to m2.
    """
    info = information_from(lin)
    cov, eig = covariance_from(info)
    rows = np.flatnonzero(k >= 0)
    if not len(rows):
        return cov, eig
    sub, kr = problem.select(rows), k[rows]
    u = _bearing_unit(sub, kr)
    res, w, jac = (a[rows] for a in lin)
    g = np.einsum("bmi,bm->bi", jac, w * res)
    a = np.maximum(np.einsum("bi,bij,bj->b", u, info[rows], u), 1e-300)
    rho = 1.0 / np.sqrt(a)
    alpha = -np.einsum("bi,bi->b", u, g) / a / rho
    lam = np.sqrt(2.0 / np.pi) / erfcx(alpha / np.sqrt(2.0))
    m2 = rho**2 * np.maximum(1.0 + alpha**2 - alpha * lam, 0.0)
    dist = np.maximum(np.sqrt(m2), ON_SENSOR_M)
    point = sub.sensors_m[np.arange(len(rows)), kr] + dist[:, None] * u
    c, _ = covariance_from(information_from(linearise(sub, point)))
    along = np.einsum("bi,bij,bj->b", u, c, u)
    scale = np.sqrt(np.maximum(m2, ON_SENSOR_M**2) / along) - 1.0
    stretch = np.eye(problem.dims)[None] + scale[:, None, None] * u[:, :, None] * u[:, None, :]
    c = stretch @ c @ stretch.transpose(0, 2, 1)
    cov[rows] = c
    eig[rows] = 1.0 / np.linalg.eigvalsh(c)[:, ::-1]
    return cov, eig


def _bearing_unit(problem: Problem, k: IntArray) -> FloatArray:
    """Unit vectors (B, d) of sensor k's measured bearing in each row (eq. 3.3's k_i, :func:`.wls.directions`)."""
    return directions(problem)[np.arange(len(k)), k]


# Points searched along a sensor's ray, as fractions of the search box side: the sensor itself, then
# geometric steps from 1 mm (at a 10 m box) out; the best one is polished by the solver.
_RAY_STEPS = np.concatenate([[0.0], np.geomspace(1e-4, 1.0, 25)])


def settle(problem: Problem, r_m: FloatArray) -> tuple[FloatArray, IntArray, Linearisation]:
    """Positions (B, d) as they are judged: a row on a sensor moved exactly onto it, a row that is not finite
    set to 0; the sensor each row sits on (-1: none, or not finite); the :func:`boundary_linearisation` there."""
    finite: NDArray[np.bool_] = np.all(np.isfinite(r_m), axis=1)
    r = np.where(finite[:, None], r_m, 0.0)
    k = np.where(finite, on_sensor(problem, r), -1)
    r = snap(problem, r, k)
    return r, k, boundary_linearisation(problem, r, k)


def fit_cost(problem: Problem, r_m: FloatArray) -> FloatArray:
    """chi^2 (B,) at positions (B, d), an estimate on a sensor counting that sensor's residual as zero; inf
    where the position is not finite."""
    _, _, (res, w, _) = settle(problem, r_m)
    return np.where(np.all(np.isfinite(r_m), axis=1), (res * res * w).sum(axis=1), np.inf)


def _sensor_z2(problem: Problem, b: IntArray, i: IntArray, k: IntArray) -> FloatArray:
    """z^2 of sensor i's measurements at sensor k's position in problem b, for index arrays that broadcast
    together (flat pairs, or a grid such as (B, 1, 1), (1, P, 1), (1, 1, N)); 0 where i == k (at its own
    position a sensor's residual counts as zero)."""
    s, n = problem.sensors_m, problem.sensors_m.shape[1]
    off = s[b, k] - s[b, i]  # from sensor i to sensor k, (..., d)
    h2 = np.maximum(off[..., 0] ** 2 + off[..., 1] ** 2, 1e-18)
    var = problem.sigma_rad[b, i] ** 2
    if problem.position_sigma_m is not None:
        var = var + problem.position_sigma_m[b, i] ** 2 / h2
    z2 = wrap(problem.measured_rad[b, i] - np.arctan2(off[..., 1], off[..., 0])) ** 2 / var
    if problem.dims == 3:
        var_el = problem.sigma_rad[b, n + i] ** 2
        if problem.position_sigma_m is not None:
            var_el = var_el + problem.position_sigma_m[b, i] ** 2 / (h2 + off[..., 2] ** 2)
        z2 = z2 + wrap(problem.measured_rad[b, n + i] - np.arctan2(off[..., 2], np.sqrt(h2))) ** 2 / var_el
    return np.asarray(np.where(i == k, 0.0, z2), dtype=np.float64)


def _grid(n_rows: int, n_from: int, n_to: int) -> tuple[IntArray, IntArray, IntArray]:
    """Broadcasting indices (B, 1, 1), (1, n_from, 1), (1, 1, n_to) for :func:`_sensor_z2`."""
    return (np.arange(n_rows)[:, None, None], np.arange(n_from)[None, :, None], np.arange(n_to)[None, None, :])


def at_sensors(problem: Problem) -> FloatArray:
    """chi^2 (B, N) of the position of each sensor itself (the supremum along its own ray)."""
    n_rows, n = problem.sensors_m.shape[:2]
    return np.asarray(_sensor_z2(problem, *_grid(n_rows, n, n)).sum(axis=1), dtype=np.float64)


# Sensors whose terms bound a sensor position's chi^2 from below before the full sum is taken.
_PROBES = 3


def sensors_fitting_better(problem: Problem, cost: FloatArray) -> NDArray[np.bool_]:
    """(B, N) mask of the sensors whose own position has a chi^2 below ``cost`` (B,): exactly
    ``at_sensors(problem) < cost[:, None]``, at a fraction of its O(B N^2) work.

    The terms of a few sensors are a lower bound of the sum (every term is >= 0), and a sensor far from the
    source is already out of reach on them; only the sensors left get the full sum.
    """
    n_rows, n = problem.sensors_m.shape[:2]
    probes = min(n, _PROBES)
    low = _sensor_z2(problem, *_grid(n_rows, probes, n)).sum(axis=1)
    rows, ks = np.nonzero(low < cost[:, None])
    full = _sensor_z2(problem, rows[:, None], np.arange(n)[None, :], ks[:, None]).sum(axis=1)
    out = np.zeros((n_rows, n), dtype=bool)
    out[rows, ks] = full < cost[rows]
    return out


def along_rays(problem: Problem, rows: IntArray, ks: IntArray, range_m: float,
               box_m: tuple[FloatArray, FloatArray] | None = None) -> tuple[FloatArray, FloatArray]:
    """Best point (P, d) on sensor ``ks``'s measured ray in problem ``rows`` (P pairs) and its chi^2 (P,).

    On the ray the sensor's own residual is zero, so this is a 1-D search of the others' likelihood, over
    t in [0, range_m]; t = 0 is the sensor (the supremum of the limit along the ray). A pair whose cost
    still falls at t = range_m (bearings that do not meet along the ray) gets cost inf: nothing was found.
    ``box_m`` = (low, high), each (P, d): only the ray's points inside it count (the solver's search box;
    a point outside it is not a candidate, however well it fits), and the search ends where the ray leaves
    the box (cost still falling there: inf, as at t = range_m).
    """
    sub = problem.select(rows)
    p, d = len(rows), problem.dims
    u = _bearing_unit(sub, ks)
    t = _RAY_STEPS * range_m
    pts = sub.sensors_m[np.arange(p), ks][:, None, :] + t[None, :, None] * u[:, None, :]
    rep = sub.select(np.repeat(np.arange(p), len(t)))
    res, w, _ = boundary_linearisation(rep, pts.reshape(-1, d), np.repeat(ks, len(t)))
    cost = (res * res * w).sum(axis=1).reshape(p, len(t))
    last = np.full(p, len(t) - 1)
    if box_m is not None:
        # The ray meets the (convex) box in one interval of t: its last sample ends the search.
        inside = np.all((pts >= box_m[0][:, None, :]) & (pts <= box_m[1][:, None, :]), axis=2)
        cost = np.where(inside, cost, np.inf)
        last = len(t) - 1 - np.argmax(inside[:, ::-1], axis=1)
    best = np.argmin(cost, axis=1)
    found = cost[np.arange(p), best]
    return pts[np.arange(p), best], np.where(best < last, found, np.inf)
