"""Pairwise closest points of bearing lines: the candidates of C-DOA, of robust starts and of association."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .model import FloatArray

# |sin| of the angle between two lines below which they are taken as parallel (about 0.06 degree).
PARALLEL_SIN = 1e-3


def pair_indices(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """All index pairs i < j of n items."""
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.intp), j.astype(np.intp)


def closest_points(
    s_i: FloatArray, k_i: FloatArray, s_j: FloatArray, k_j: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Closest points of lines s_i + t_i k_i and s_j + t_j k_j (2-D intersection; 3-D skew-line midpoint).

    Parameters
    ----------
    s_i, s_j : ndarray, shape (..., d)
        Line origins (sensor positions), metres.
    k_i, k_j : ndarray, shape (..., d)
        Unit directions.

    Returns
    -------
    point_m : ndarray, shape (..., d)
        Midpoint of the shortest segment joining the lines (section 3.2, Figure 3.2); NaN if parallel.
    t_i, t_j : ndarray, shape (...)
        Signed distances along each line; both positive means the rays meet in front of both sensors.
    parallel : ndarray of bool, shape (...)
        Lines closer to parallel than ``PARALLEL_SIN``.
    """
    delta = s_j - s_i
    c = np.sum(k_i * k_j, axis=-1)
    a = np.sum(k_i * delta, axis=-1)
    b = np.sum(k_j * delta, axis=-1)
    det = 1.0 - c * c
    parallel = det < PARALLEL_SIN**2
    inv = np.where(parallel, np.nan, 1.0 / np.where(parallel, 1.0, det))
    t_i = (a - c * b) * inv
    t_j = (c * a - b) * inv
    point = 0.5 * (s_i + t_i[..., None] * k_i + s_j + t_j[..., None] * k_j)
    return point, t_i, t_j, parallel
