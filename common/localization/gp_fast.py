"""GP-DOA fast: the nested unimodal binary search (UBS) of section 4.2 over the GP-DOA grid.

For each probed index the search also probes its left neighbour and jumps towards the higher one, so a
unimodal axis of n points costs about 2 log2(n) evaluations. In d dimensions the searches nest: the value
of an index on axis k is the maximum over the remaining axes, found by a UBS of its own, so the cost is
(2 log2 n)^d likelihood evaluations. All probes of one level are evaluated in one vectorised call. The
likelihood is compared in the log domain, where the plateaus the thesis walked across (underflowed
products) do not occur; an exact tie moves right.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .gp import grid_centre, log_likelihood
from .model import FloatArray, Problem, wrap

IntArray = NDArray[np.intp]
Leaf = Callable[[IntArray], FloatArray]


def _ubs(leaf: Leaf, prefixes: IntArray, n: int, dims: int) -> tuple[IntArray, FloatArray]:
    """UBS over axis ``prefixes.shape[1]`` for each prefix (K, k); returns best full indices and values.

    Returns
    -------
    best : ndarray of int, shape (K, dims)
        Index of the maximum over the remaining axes for each prefix.
    value : ndarray, shape (K,)
        Log-likelihood there.
    """
    k = len(prefixes)
    lo = np.zeros(k, dtype=np.intp)
    hi = np.full(k, n - 1, dtype=np.intp)
    while np.any(hi > lo):
        mid = (lo + hi + 1) // 2
        probe = np.concatenate([np.column_stack([prefixes, mid]), np.column_stack([prefixes, mid - 1])])
        _, val = _value(leaf, probe, n, dims)
        left_higher = val[k:] > val[:k]
        hi = np.where(left_higher, mid - 1, hi)
        lo = np.where(left_higher, lo, mid)
    return _value(leaf, np.column_stack([prefixes, lo]), n, dims)


def _value(leaf: Leaf, prefixes: IntArray, n: int, dims: int) -> tuple[IntArray, FloatArray]:
    if prefixes.shape[1] == dims:
        return prefixes, leaf(prefixes)
    return _ubs(leaf, prefixes, n, dims)


def _leaf(problem: Problem, origin_m: FloatArray, precision_m: float) -> Leaf:
    """Log-likelihood at grid indices (K, d), with the per-problem constants hoisted out of the search."""
    if problem.dims == 3 or problem.position_sigma_m is not None:
        return lambda idx: log_likelihood(problem, origin_m + precision_m * idx)
    sx, sy = problem.sensors_m[0, :, 0], problem.sensors_m[0, :, 1]
    phi = problem.measured_rad[0]
    half_w = 0.5 / problem.sigma_rad[0] ** 2

    def leaf(idx: IntArray) -> FloatArray:
        q = origin_m + precision_m * idx
        ang = wrap(np.arctan2(q[:, 1:2] - sy, q[:, 0:1] - sx) - phi)
        return -(ang * ang) @ half_w

    return leaf


def gp_fast(problem: Problem, range_m: float, precision_m: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """GP-DOA fast estimate for each problem of the batch: (B, d) positions and ok (B,).

    The grid (side ``range_m``, spacing ``precision_m``) is centred on the WLS-DOA solution.
    """
    d = problem.dims
    n = round(range_m / precision_m) + 1
    centres = grid_centre(problem)
    out = np.full_like(centres, np.nan)
    for b, c in enumerate(centres):
        if not np.all(np.isfinite(c)):
            continue
        origin = c - 0.5 * range_m
        leaf = _leaf(problem.select(slice(b, b + 1)), origin, precision_m)
        best, _ = _ubs(leaf, np.zeros((1, 0), dtype=np.intp), n, d)
        out[b] = origin + precision_m * best[0]
    return out, np.all(np.isfinite(out), axis=1)
