"""GP-DOA basic: the Gaussian-probability map over a grid and its argmax (section 4.1, eq. 4.5; 3-D eq. 4.9).

Products of Gaussians are evaluated as sums of their logarithms: the argmax is the same and nothing
underflows. The grid has side ``range_m`` and spacing ``precision_m`` (appendix A.4 ``range`` and
``precision_grid``) and is centred on the WLS-DOA solution, as the thesis' ROS package does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .ml import pairwise_start
from .model import FloatArray, Problem, effective_sigma, wrap
from .wls import directions, wls

# Grid points evaluated per vectorised chunk, and the most GP-DOA basic accepts in one estimate.
_CHUNK = 1 << 16
MAX_GRID_POINTS = 1 << 26


def log_likelihood(problem: Problem, points_m: FloatArray) -> FloatArray:
    """log G(q) + const of eq. 4.5 (2-D) or eq. 4.9 (3-D) at points q, for a batch-of-one problem.

    Parameters
    ----------
    problem : Problem
        A single problem (B = 1) with N sensors.
    points_m : ndarray, shape (P, d)
        Candidate source positions q.

    Returns
    -------
    ndarray, shape (P,)
        -sum_i angle_i(q)^2 / (2 sigma_i^2), where angle_i is the wrapped azimuth difference (2-D) or the
        angle alpha_i between the measured direction and s_i->q (3-D, eq. 4.7).
    """
    s = problem.sensors_m[0]
    n = len(s)
    off = points_m[:, None, :] - s[None, :, :]
    rep = Problem(np.broadcast_to(s, (len(points_m), n, s.shape[1])),
                  np.broadcast_to(problem.measured_rad, (len(points_m), problem.measured_rad.shape[1])),
                  np.broadcast_to(problem.sigma_rad, (len(points_m), problem.sigma_rad.shape[1])),
                  None if problem.position_sigma_m is None else
                  np.broadcast_to(problem.position_sigma_m, (len(points_m), n)))
    sig = effective_sigma(rep, points_m)[:, :n]
    if problem.dims == 2:
        ang = wrap(np.arctan2(off[..., 1], off[..., 0]) - problem.measured_rad[0][None, :])
    else:
        p = directions(problem)[0]
        cos = np.sum(off * p[None], axis=-1) / np.maximum(np.linalg.norm(off, axis=-1), 1e-12)
        ang = np.arccos(np.clip(cos, -1.0, 1.0))
    return np.asarray(-0.5 * np.sum((ang / sig) ** 2, axis=1), dtype=np.float64)


def grid_centre(problem: Problem) -> FloatArray:
    """Centre of the GP-DOA grid: WLS-DOA (appendix A.4), else the best ray intersection; shape (B, d)."""
    r, singular = wls(problem)
    if np.any(singular):
        r[singular] = pairwise_start(problem.select(singular))
    return r


def _axes(centre: FloatArray, range_m: float, precision_m: float) -> list[FloatArray]:
    n = round(range_m / precision_m) + 1
    return [c - 0.5 * range_m + precision_m * np.arange(n) for c in centre]


def gp_basic(problem: Problem, range_m: float, precision_m: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Brute-force argmax of eq. 4.5/4.9 over the whole grid, eq. 4.6; returns (B, d) and ok (B,).

    Raises ValueError when the grid would exceed ``MAX_GRID_POINTS`` points (use "gp-fast" or a coarser
    ``precision_m``).
    """
    d = problem.dims
    npts = (round(range_m / precision_m) + 1) ** d
    if npts > MAX_GRID_POINTS:
        raise ValueError(f"GP-DOA basic grid of {npts:.3g} points exceeds {MAX_GRID_POINTS}: raise precision_m "
                         "or use method='gp-fast'")
    centres = grid_centre(problem)
    out = np.full_like(centres, np.nan)
    for b, c in enumerate(centres):
        if np.all(np.isfinite(c)):
            out[b] = _argmax_on_grid(problem.select(slice(b, b + 1)), _axes(c, range_m, precision_m))
    return out, np.all(np.isfinite(out), axis=1)


def _argmax_on_grid(problem: Problem, axes: list[FloatArray]) -> FloatArray:
    shape = tuple(len(a) for a in axes)
    best_val, best_pt = -np.inf, np.full(len(axes), np.nan)
    total = int(np.prod(shape))
    for start in range(0, total, _CHUNK):
        idx = np.unravel_index(np.arange(start, min(total, start + _CHUNK)), shape)
        pts = np.stack([a[i] for a, i in zip(axes, idx, strict=True)], axis=1)
        ll = log_likelihood(problem, pts)
        j = int(np.argmax(ll))
        if ll[j] > best_val:
            best_val, best_pt = float(ll[j]), pts[j]
    return best_pt
