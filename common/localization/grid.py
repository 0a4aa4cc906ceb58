"""GB-DOA: Griffin's grid search on the angular distance, refined coarse-to-fine (section 3.5, eq. 3.15-3.17)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .gp import grid_centre
from .model import FloatArray, Problem, wrap
from .wls import directions

POINTS_PER_AXIS = 41
# Each refinement keeps +-KEEP_STEPS coarse steps around the best point.
KEEP_STEPS = 2


def angular_cost(problem: Problem, points_m: FloatArray) -> FloatArray:
    """sum_i A(phi_i, Phi_i,q)^2 of eq. 3.16 for a batch-of-one problem at points (P, d); shape (P,).

    A(X, Y) = 2 asin(|e^jX - e^jY| / 2) (eq. 3.15) equals |wrap(X - Y)|, which is what is computed. In 3-D
    A is the angle between the measured direction and s_i->q. All sensors weigh the same, as in the thesis.
    """
    s = problem.sensors_m[0]
    off = points_m[:, None, :] - s[None]
    if problem.dims == 2:
        ang = wrap(np.arctan2(off[..., 1], off[..., 0]) - problem.measured_rad[0][None, :])
    else:
        cos = np.sum(off * directions(problem)[0][None], axis=-1) / np.maximum(np.linalg.norm(off, axis=-1),
                                                                               1e-12)
        ang = np.arccos(np.clip(cos, -1.0, 1.0))
    return np.asarray(np.sum(ang * ang, axis=1), dtype=np.float64)


def _search(problem: Problem, centre: FloatArray, range_m: float, precision_m: float) -> FloatArray:
    step = range_m / (POINTS_PER_AXIS - 1)
    offsets = np.arange(POINTS_PER_AXIS) - (POINTS_PER_AXIS - 1) / 2
    mesh = np.stack(np.meshgrid(*([offsets] * problem.dims), indexing="ij"), axis=-1).reshape(-1, problem.dims)
    best = centre
    while True:
        pts = best + step * mesh
        best = pts[int(np.argmin(angular_cost(problem, pts)))]
        if step <= precision_m:
            return np.asarray(best, dtype=np.float64)
        step = max(precision_m, 2 * KEEP_STEPS * step / (POINTS_PER_AXIS - 1))


def grid_based(problem: Problem, range_m: float, precision_m: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """GB-DOA estimate for each problem: a ``range_m`` grid around WLS-DOA refined to ``precision_m``.

    Returns positions (B, d) and ok (B,).
    """
    centres = grid_centre(problem)
    out = np.full_like(centres, np.nan)
    for b, c in enumerate(centres):
        if np.all(np.isfinite(c)):
            out[b] = _search(problem.select(slice(b, b + 1)), c, range_m, precision_m)
    return out, np.all(np.isfinite(out), axis=1)
