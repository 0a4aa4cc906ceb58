"""C-DOA: the centroid of the pairwise intersections of the bearing lines (section 3.2, eq. 3.1-3.2)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .intersections import closest_points, pair_indices
from .model import FloatArray, Problem
from .wls import directions


def centroid(problem: Problem) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Mean of the intersection points o_(i,j) over all non-parallel pairs (eq. 3.2).

    In 3-D a pair of skew lines contributes the midpoint of their shortest joining segment (Figure 3.2).
    Lines have no direction here, as in the thesis: an intersection behind a sensor counts like any other.

    Returns
    -------
    r_m : ndarray, shape (B, d)
        Centroid; NaN where every pair is parallel.
    ok : ndarray of bool, shape (B,)
        True where at least one pair intersects.
    """
    n = problem.sensors_m.shape[1]
    i, j = pair_indices(n)
    k = directions(problem)
    s = problem.sensors_m
    pts, _, _, parallel = closest_points(s[:, i], k[:, i], s[:, j], k[:, j])
    used = ~parallel
    count = np.sum(used, axis=1)
    total = np.sum(np.where(used[..., None], pts, 0.0), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = total / count[:, None]
    return np.asarray(r, dtype=np.float64), count > 0
