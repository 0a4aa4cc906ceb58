"""ML-DOA: maximum likelihood of the Gaussian angular model by Levenberg–Marquardt.

The likelihood is the one GP-DOA evaluates on a grid (eq. 4.5 in 2-D; in 3-D the azimuth/elevation model
of :mod:`.model` rather than the isotropic eq. 4.9), maximised here by continuous optimisation of the
wrapped angular residuals. It starts from a range-reweighted WLS-DOA solution and, when that start lies
behind a sensor (the WLS lines have no direction) or is undetermined, from the best pairwise ray
intersection.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .intersections import closest_points, pair_indices
from .model import FloatArray, Problem, chi2, effective_sigma, jacobian, residuals
from .wls import directions, sensor_weights, wls_solve


def reweighted_wls(problem: Problem) -> tuple[FloatArray, NDArray[np.bool_]]:
    """WLS-DOA, then once more with weights 1 / (sigma^2 rho^2 + position_sigma^2), shape (B, d).

    Weighting the point-to-line distances by the range rho makes them angular residuals, which is what the
    likelihood compares; the first pass supplies rho.
    """
    k = directions(problem)
    w = sensor_weights(problem)
    r, singular = wls_solve(problem.sensors_m, k, w)
    ok = ~singular
    if np.any(ok):
        rho2 = np.sum((r[ok, None, :] - problem.sensors_m[ok]) ** 2, axis=-1)
        n = problem.sensors_m.shape[1]
        var = problem.sigma_rad[ok, :n] ** 2 * rho2
        if problem.position_sigma_m is not None:
            var = var + problem.position_sigma_m[ok] ** 2
        r2, _ = wls_solve(problem.sensors_m[ok], k[ok], 1.0 / np.maximum(var, 1e-18))
        r[ok] = np.where(np.isfinite(r2), r2, r[ok])
    return r, singular


def pairwise_start(problem: Problem) -> FloatArray:
    """Best ray intersection (in front of both sensors) by the likelihood, shape (B, d); NaN if none."""
    bsz, n, d = problem.sensors_m.shape
    i, j = pair_indices(n)
    k = directions(problem)
    s = problem.sensors_m
    pts, t_i, t_j, parallel = closest_points(s[:, i], k[:, i], s[:, j], k[:, j])
    valid = (t_i > 0) & (t_j > 0) & ~parallel
    flat = np.where(valid[..., None], pts, 0.0).reshape(bsz * len(i), d)
    rep = problem.select(np.repeat(np.arange(bsz), len(i)))
    cost = np.where(valid, chi2(rep, flat).reshape(bsz, len(i)), np.inf)
    best = np.argmin(cost, axis=1)
    out = pts[np.arange(bsz), best]
    out[~np.isfinite(cost[np.arange(bsz), best])] = np.nan
    return np.asarray(out, dtype=np.float64)


def robust_start(problem: Problem) -> FloatArray:
    """Starting point for :func:`levenberg_marquardt`, shape (B, d); NaN where no start exists."""
    r, singular = reweighted_wls(problem)
    behind = np.zeros(len(r), dtype=bool)
    fine = ~singular
    if np.any(fine):
        behind[fine] = np.any(np.abs(residuals(problem.select(fine), r[fine])) > 0.5 * np.pi, axis=1)
    redo = singular | behind
    if np.any(redo):
        alt = pairwise_start(problem.select(redo))
        rows = np.flatnonzero(redo)
        if np.any(behind):
            sub = problem.select(rows)
            keep_wls = behind[rows] & (chi2(sub, np.nan_to_num(r[rows])) <= chi2(sub, np.nan_to_num(alt)))
            alt[keep_wls] = r[rows][keep_wls]
        r[rows] = alt
    return r


def _step(problem: Problem, r: FloatArray, res: FloatArray, sig: FloatArray, lam: FloatArray) -> FloatArray:
    jac = jacobian(problem, r)
    wj = jac / (sig**2)[..., None]
    h = np.einsum("bmi,bmj->bij", wj, jac)
    g = np.einsum("bmi,bm->bi", wj, res)
    diag = np.einsum("bii->bi", h)
    damp = lam[:, None] * diag + 1e-12 * np.sum(diag, axis=1, keepdims=True) + 1e-300
    h = h + damp[..., None] * np.eye(r.shape[1])
    return np.asarray(np.linalg.solve(h, g[..., None])[..., 0], dtype=np.float64)


def levenberg_marquardt(
    problem: Problem, r0_m: FloatArray, *, max_iter: int = 50, tol_m: float = 1e-9
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Minimise sum_i (wrap(phi_i - beta_i(r)) / sigma_i)^2 from ``r0_m`` (B, d).

    Returns the positions (B, d) and a converged flag (B,). Rows whose start is NaN stay NaN.
    """
    r = np.array(r0_m, dtype=np.float64)
    active = np.all(np.isfinite(r), axis=1)
    converged = np.zeros(len(r), dtype=bool)
    lam = np.full(len(r), 1e-4)
    sub = problem.select(active)
    ra = r[active]
    res = residuals(sub, ra)
    sig = effective_sigma(sub, ra)
    cost = np.sum((res / sig) ** 2, axis=1)
    idx = np.flatnonzero(active)
    for _ in range(max_iter):
        if len(idx) == 0:
            break
        delta = _step(sub, ra, res, sig, lam)
        trial = ra + delta
        res_t, sig_t = residuals(sub, trial), effective_sigma(sub, trial)
        cost_t = np.sum((res_t / sig_t) ** 2, axis=1)
        better = cost_t <= cost
        ra = np.where(better[:, None], trial, ra)
        res = np.where(better[:, None], res_t, res)
        sig = np.where(better[:, None], sig_t, sig)
        done = better & (np.linalg.norm(delta, axis=1) <= tol_m * (1.0 + np.linalg.norm(ra, axis=1)))
        done |= better & (cost - cost_t <= 1e-14 * (1.0 + cost))
        cost = np.where(better, cost_t, cost)
        lam = np.where(better, lam * 0.3, lam * 10.0)
        done |= lam > 1e12
        r[idx] = ra
        converged[idx[done]] = True
        keep = ~done
        idx, ra, res, sig, cost, lam = idx[keep], ra[keep], res[keep], sig[keep], cost[keep], lam[keep]
        sub = sub.select(keep)
    return r, converged


def ml(problem: Problem) -> tuple[FloatArray, NDArray[np.bool_]]:
    """ML-DOA estimate of a batch: robust start, then Levenberg–Marquardt. Returns (B, d) and converged."""
    return levenberg_marquardt(problem, robust_start(problem))
