"""ML-DOA: maximum likelihood of the Gaussian angular model by Levenberg–Marquardt.

The likelihood is the one GP-DOA evaluates on a grid (eq. 4.5 in 2-D; in 3-D the azimuth/elevation model
of :mod:`.model` rather than the isotropic eq. 4.9), maximised here by continuous optimisation of the
wrapped angular residuals. It starts from a range-reweighted WLS-DOA solution and, when that start lies
behind a sensor (the WLS lines have no direction) or is undetermined, from the best pairwise ray
intersection. Near a sensor the likelihood can have its supremum on that sensor (see :mod:`.boundary`): the
points along each sensor's own ray, the sensor included, are candidates too whenever they could beat the fit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .boundary import along_rays, at_sensors, fit_cost, sensors_fitting_better
from .intersections import closest_points, pair_indices
from .model import FloatArray, Linearisation, Problem, chi2, last_axis_pair, linearise, residuals, sensors_behind
from .wls import directions, sensor_weights, wls_solve


def _zero_nan(x: FloatArray) -> FloatArray:
    """``np.nan_to_num(x)`` (NaN and inf to finite values), without its cost when all are finite already."""
    return x if np.isfinite(x).all() else np.nan_to_num(x)


def reweighted_wls(problem: Problem) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """WLS-DOA, then once more with weights 1 / (sigma^2 rho^2 + position_sigma^2).

    Weighting the point-to-line distances by the range rho makes them angular residuals, which is what the
    likelihood compares; the first pass supplies rho. Returns the reweighted solution (B, d), the
    singular flags (B,) and the plain WLS-DOA solution (B, d).
    """
    k = directions(problem)
    r, singular = wls_solve(problem.sensors_m, k, sensor_weights(problem))
    rows = slice(None) if not singular.any() else ~singular
    n = problem.sensors_m.shape[1]
    rho2 = ((_zero_nan(r[rows])[:, None, :] - problem.sensors_m[rows]) ** 2).sum(axis=-1)
    var = problem.sigma_rad[rows, :n] ** 2 * rho2
    if problem.position_sigma_m is not None:
        var = var + problem.position_sigma_m[rows] ** 2
    r2, _ = wls_solve(problem.sensors_m[rows], k[rows], 1.0 / np.maximum(var, 1e-18))
    out = r.copy()
    out[rows] = np.where(np.isfinite(r2), r2, r[rows])
    return out, singular, r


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


def robust_start(problem: Problem) -> tuple[FloatArray, FloatArray]:
    """Starting point for :func:`levenberg_marquardt` (B, d), NaN where none exists, and the centre of the
    search box (B, d): the plain WLS-DOA solution where it exists (appendix A.4), else the start."""
    r, singular, plain = reweighted_wls(problem)
    behind = np.zeros(len(r), dtype=bool)
    if not singular.all():
        fine = slice(None) if not singular.any() else ~singular
        sub = problem.select(fine)
        behind[fine] = sensors_behind(sub, residuals(sub, r[fine])).any(axis=1)
    redo = singular | behind
    if np.any(redo):
        alt = pairwise_start(problem.select(redo))
        rows = np.flatnonzero(redo)
        if np.any(behind):
            sub = problem.select(rows)
            keep_wls = behind[rows] & (chi2(sub, _zero_nan(r[rows])) <= chi2(sub, _zero_nan(alt)))
            alt[keep_wls] = r[rows][keep_wls]
        r[rows] = alt
    centre = np.where(np.isfinite(plain), plain, r)
    return r, centre


def _step(lin: Linearisation, lam: FloatArray) -> FloatArray:
    """Levenberg–Marquardt step solving (H + lam diag H) delta = J^T W res, shape (B, d)."""
    res, w, jac = lin
    if jac.shape[2] == 2:
        return _step_2d(res, w, jac, lam)
    wj = jac * w[..., None]
    h = np.matmul(wj.transpose(0, 2, 1), jac)
    g = np.matmul(wj.transpose(0, 2, 1), res[..., None])
    diag = np.diagonal(h, axis1=1, axis2=2)
    damp = lam[:, None] * diag + 1e-12 * diag.sum(axis=1, keepdims=True) + 1e-300
    h = h + damp[..., None] * np.eye(jac.shape[2])
    return np.asarray(np.linalg.solve(h, g)[..., 0], dtype=np.float64)


def _step_2d(res: FloatArray, w: FloatArray, jac: FloatArray, lam: FloatArray) -> FloatArray:
    """:func:`_step` for 2-D positions, the 2x2 system solved in closed form: same step to rounding, without
    the per-call cost of a batched LAPACK solve that dominates a single estimate's few iterations."""
    wj = jac * w[..., None]
    h = np.matmul(wj.transpose(0, 2, 1), jac)
    g = np.matmul(wj.transpose(0, 2, 1), res[..., None])
    a, b, c, gx, gy = h[:, 0, 0], h[:, 0, 1], h[:, 1, 1], g[:, 0, 0], g[:, 1, 0]
    floor = 1e-12 * (a + c) + 1e-300
    a, c = a + lam * a + floor, c + lam * c + floor
    det = a * c - b * b
    return last_axis_pair((c * gx - b * gy) / det, (a * gy - b * gx) / det)


def levenberg_marquardt(
    problem: Problem, r0_m: FloatArray, *, max_iter: int = 50, tol_m: float = 1e-6,
    box_m: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Minimise sum_i (wrap(phi_i - beta_i(r)) / sigma_i)^2 from ``r0_m`` (B, d).

    Returns the positions (B, d) and a converged flag (B,). Rows whose start is NaN stay NaN.
    A row stops when its step is below ``tol_m`` (relative to 1 + |r|) or the cost stops decreasing.
    ``box_m`` = (low, high), each (B, d), confines the iterates (projected steps), like GP-DOA's grid.
    """
    valid = np.all(np.isfinite(r0_m), axis=1)
    r = np.full_like(r0_m, np.nan)
    converged = np.zeros(len(r), dtype=bool)
    # Rows are independent: only the ones still iterating are carried on (most stop within a few steps,
    # and a few slow ones would otherwise keep the whole batch's arrays in every iteration).
    rows = np.flatnonzero(valid)
    sub, x = problem.select(rows), r0_m[rows]
    lo, hi = (None, None) if box_m is None else (box_m[0][rows], box_m[1][rows])
    lin = linearise(sub, x)
    cost = (lin[0] ** 2 * lin[1]).sum(axis=1)
    lam = np.full(len(x), 1e-3)
    for _ in range(max_iter):
        if not len(rows):
            break
        delta = _step(lin, lam)
        trial = x + delta if lo is None or hi is None else np.clip(x + delta, lo, hi)
        lin_t = linearise(sub, trial)
        cost_t = (lin_t[0] ** 2 * lin_t[1]).sum(axis=1)
        better = cost_t <= cost
        # Judged on the move actually made: at the box's wall the projected step is zero there (a
        # constrained optimum) while the unprojected one keeps pointing outwards.
        move = trial - x
        small = (move * move).sum(axis=1) <= tol_m**2 * (1.0 + (trial * trial).sum(axis=1))
        done = better & (small | (cost - cost_t <= 1e-12 * (1.0 + cost)))
        if better.all():
            x, lin, cost = trial, lin_t, cost_t
        else:
            x = np.where(better[:, None], trial, x)
            lin = tuple(np.where(better.reshape((-1,) + (1,) * (a.ndim - 1)), b, a)  # type: ignore[assignment]
                        for a, b in zip(lin, lin_t, strict=True))
            cost = np.where(better, cost_t, cost)
        lam = np.where(better, lam * 0.3, lam * 10.0)
        done |= lam > 1e10
        if done.any():
            r[rows[done]], converged[rows[done]] = x[done], True
            keep = ~done
            rows, sub, x, cost, lam = rows[keep], sub.select(keep), x[keep], cost[keep], lam[keep]
            lin = tuple(a[keep] for a in lin)
            if lo is not None and hi is not None:
                lo, hi = lo[keep], hi[keep]
    r[rows] = x
    return r, converged


def _too_high(problem: Problem, cost: FloatArray) -> NDArray[np.bool_]:
    """Rows whose chi^2 ``cost`` (B,) is far above its expectation M (a 4-sigma excess)."""
    m = problem.measured_rad.shape[1]
    return np.asarray(cost > m + 4.0 * np.sqrt(2.0 * m))


def _inconsistent(problem: Problem, r: FloatArray) -> NDArray[np.bool_]:
    """Rows whose chi^2 at ``r`` is :func:`_too_high`: a worse optimum is suspected."""
    return _too_high(problem, chi2(problem, _zero_nan(r)))


def ml(problem: Problem, range_m: float = 10.0) -> tuple[FloatArray, NDArray[np.bool_]]:
    """ML-DOA estimate of a batch, shape (B, d), and converged flags (B,).

    Levenberg–Marquardt from the robust start, confined to the GP-DOA search box (side ``range_m``
    centred on WLS-DOA), so that when the likelihood keeps rising towards infinity (diverging bearings) the
    answer stays where GP-DOA would look. Rows whose fit is statistically inconsistent are re-solved from
    the best pairwise ray intersection and the better optimum is kept.
    """
    start, centre = robust_start(problem)
    box = (centre - 0.5 * range_m, centre + 0.5 * range_m)
    start = np.clip(start, box[0], box[1])
    r, conv = levenberg_marquardt(problem, start, box_m=box)
    redo = np.flatnonzero(_inconsistent(problem, r) & np.isfinite(start).all(axis=1))
    if len(redo):
        sub = problem.select(redo)
        alt_start = np.clip(pairwise_start(sub), box[0][redo], box[1][redo])
        alt, alt_conv = levenberg_marquardt(sub, alt_start, box_m=(box[0][redo], box[1][redo]))
        better = np.isfinite(alt).all(axis=1) & (chi2(sub, _zero_nan(alt)) < chi2(sub, _zero_nan(r[redo])))
        r[redo[better]], conv[redo[better]] = alt[better], alt_conv[better]
    r, conv, cost = _on_rays(problem, r, conv, box, range_m)
    # The box stands for "where GP-DOA would look"; where the bearings reject all of it (no fit, or an
    # inconsistent one: a source beside a sensor that near-parallel bearings put the box far from), a
    # sensor's ray is followed beyond it.
    out = np.flatnonzero(~np.isfinite(cost) | _too_high(problem, cost))
    if len(out):
        r[out], conv[out], _ = _on_rays(problem.select(out), r[out], conv[out], (box[0][out], box[1][out]), range_m,
                                     confine=False)
    # A curved, narrow valley (a source beside one sensor, seen by the others from afar) can need more than
    # the first pass's iterations: only those rows go on, when their fit is consistent (a source is there).
    unfinished = ~conv & np.isfinite(r).all(axis=1)
    slow = np.flatnonzero(unfinished & ~_inconsistent(problem, r)) if unfinished.any() else np.zeros(0, np.intp)
    if len(slow):
        r[slow], conv[slow] = levenberg_marquardt(problem.select(slow), r[slow], max_iter=200,
                                                  box_m=(box[0][slow], box[1][slow]))
    return r, conv


def _on_rays(problem: Problem, r: FloatArray, conv: NDArray[np.bool_], box: tuple[FloatArray, FloatArray],
             range_m: float, *, confine: bool = True) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Replace fits beaten by a point on a sensor's own ray (the sensor itself included, see :mod:`.boundary`).

    Searched: the sensors whose own position already fits better than the solution (so it can only
    improve), and for a row whose fit is missing, inconsistent or behind a sensor also the two sensors
    whose positions fit best. The best point per row is polished by Levenberg–Marquardt on the full problem.
    Returns the positions, converged flags and :func:`fit_cost` of each row.
    With ``confine`` only points inside the search ``box`` are candidates, as for the solver itself (points
    outside it were once accepted everywhere, which took ML out of GP-DOA's box at high bearing noise).
    """
    cur = fit_cost(problem, r)
    behind = sensors_behind(problem, residuals(problem, _zero_nan(r))).any(axis=1)
    suspect = ~np.isfinite(cur) | _too_high(problem, cur) | behind
    pick = sensors_fitting_better(problem, cur)
    sus = np.flatnonzero(suspect)
    if len(sus):
        top = np.argsort(at_sensors(problem.select(sus)), axis=1)[:, :2]
        pick[sus[:, None], top] = True
    rows, ks = np.nonzero(pick)
    if not len(rows):
        return r, conv, cur
    pts, cost = along_rays(problem, rows, ks, range_m, (box[0][rows], box[1][rows]) if confine else None)
    best = np.full(len(r), np.inf)
    np.minimum.at(best, rows, cost)
    win = np.flatnonzero(np.isfinite(cost) & (cost == best[rows]) & (cost < cur[rows]))
    _, first = np.unique(rows[win], return_index=True)
    win = win[first]
    rows, ks, pts, cost = rows[win], ks[win], pts[win], cost[win]
    pconv = np.ones(len(rows), dtype=bool)
    inner = np.flatnonzero(np.sqrt(((pts - problem.sensors_m[rows, ks]) ** 2).sum(axis=1)) > 0)
    if len(inner):
        sub, lo, hi = problem.select(rows[inner]), box[0][rows[inner]], box[1][rows[inner]]
        pol, pol_conv = levenberg_marquardt(sub, np.clip(pts[inner], lo, hi), box_m=(lo, hi))
        pol_cost = fit_cost(sub, pol)
        better = pol_cost < cost[inner]
        pts[inner[better]], pconv[inner[better]], cost[inner[better]] = pol[better], pol_conv[better], pol_cost[better]
    r[rows], conv[rows], cur[rows] = pts, pconv, cost
    return r, conv, cur

