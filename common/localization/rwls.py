"""RWLS-DOA: WLS-DOA on the subset of three or more sensors with the least average distance (section 3.4)."""

from __future__ import annotations

from collections.abc import Iterator
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from .model import FloatArray, Problem
from .wls import directions, line_distances, sensor_weights, wls_solve

# Subsets are evaluated in vectorised chunks of this many to bound memory.
_CHUNK = 4096


def _subsets(n: int, max_size: int) -> Iterator[NDArray[np.bool_]]:
    """Membership masks (chunk, n) of every subset of 3..max_size sensors."""
    buf: list[tuple[int, ...]] = []
    for size in range(3, max_size + 1):
        for combo in combinations(range(n), size):
            buf.append(combo)
            if len(buf) == _CHUNK:
                yield _masks(buf, n)
                buf = []
    if buf:
        yield _masks(buf, n)


def _masks(combos: list[tuple[int, ...]], n: int) -> NDArray[np.bool_]:
    m = np.zeros((len(combos), n), dtype=bool)
    for row, combo in enumerate(combos):
        m[row, list(combo)] = True
    return m


def _rwls_one(s: FloatArray, k: FloatArray, w: FloatArray, max_size: int) -> FloatArray:
    best_adc, best_r = np.inf, np.full(s.shape[1], np.nan)
    for masks in _subsets(len(s), max_size):
        c = len(masks)
        r, singular = wls_solve(np.broadcast_to(s, (c, *s.shape)), np.broadcast_to(k, (c, *k.shape)),
                                masks * w)
        dist = line_distances(np.broadcast_to(s, (c, *s.shape)), np.broadcast_to(k, (c, *k.shape)), r)
        adc = np.sum(np.where(masks, dist, 0.0), axis=1) / np.sum(masks, axis=1)  # eq. 3.12
        adc[singular] = np.inf
        row = int(np.argmin(adc))
        if adc[row] < best_adc:
            best_adc, best_r = float(adc[row]), r[row]
    return best_r


def rwls(problem: Problem, max_subset_size: int | None = None) -> tuple[FloatArray, NDArray[np.bool_]]:
    """RWLS-DOA estimate (eq. 3.12-3.14) for each problem of the batch.

    Parameters
    ----------
    problem : Problem
        Batch of B problems with N sensors.
    max_subset_size : int, optional
        Largest subset tried; None tries all sum_{i=3}^{N} C(N, i) subsets as the thesis defines it
        (about 10^6 at N = 20, so seconds per estimate). With fewer than 3 sensors it is plain WLS-DOA.

    Returns
    -------
    r_m : ndarray, shape (B, d)
    ok : ndarray of bool, shape (B,)
    """
    n = problem.sensors_m.shape[1]
    k, w = directions(problem), sensor_weights(problem)
    if n < 3:
        r, singular = wls_solve(problem.sensors_m, k, w)
        return r, ~singular
    top = n if max_subset_size is None else max(3, min(n, max_subset_size))
    r = np.stack([_rwls_one(problem.sensors_m[b], k[b], w[b], top) for b in range(len(k))])
    return r, np.all(np.isfinite(r), axis=1)
