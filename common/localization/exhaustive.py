"""Algorithm 1 of section 4.4: exhaustive multiple-source selection over all N_R^N_S combinations."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .checks import finish
from .detections import DetectionTable
from .estimate import Estimate
from .ml import ml
from .model import Problem, chi2

IntArray = NDArray[np.intp]
MAX_COMBINATIONS = 200_000


def _combinations(n_sensors: int, n_detections: int) -> IntArray:
    grids = np.indices((n_detections,) * n_sensors).reshape(n_sensors, -1).T
    return np.asarray(grids, dtype=np.intp)


def _batch(tab: DetectionTable, combos: IntArray) -> Problem:
    n = len(tab.positions_m)
    rows = np.arange(n)[None, :]
    meas = tab.azimuth_rad[rows, combos]
    sig = np.broadcast_to(tab.sigma_rad, meas.shape)
    if tab.elevation_rad is not None:
        esig = tab.sigma_rad if tab.elevation_sigma_rad is None else tab.elevation_sigma_rad
        meas = np.concatenate([meas, tab.elevation_rad[rows, combos]], axis=1)
        sig = np.concatenate([sig, np.broadcast_to(esig, sig.shape)], axis=1)
    ps = None if tab.position_sigma_m is None else np.broadcast_to(tab.position_sigma_m, combos.shape)
    return Problem(np.broadcast_to(tab.positions_m, (len(combos), *tab.positions_m.shape)), meas,
                   np.ascontiguousarray(sig), ps)


def algorithm1(tab: DetectionTable, *, max_range_m: float = 1000.0) -> tuple[list[Estimate], IntArray]:
    """Solve every combination of one detection per sensor and pick N_R of them greedily (Algorithm 1).

    Each combination is solved by ML and scored by its likelihood (the GP-DOA probability at its maximum,
    up to a constant); the best is taken and every combination sharing a detection with it is deleted,
    N_R times. The thesis assumes every sensor reports exactly N_R detections; so does this reference.

    Returns the estimates and the assignment (N_R, N_S) of detection indices.

    Raises
    ------
    ValueError
        If sensors report different numbers of detections, or N_R^N_S exceeds ``MAX_COMBINATIONS``.
    """
    n, m = tab.valid.shape
    if not tab.valid.all():
        raise ValueError("Algorithm 1 needs the same number of detections from every sensor")
    if float(m) ** n > MAX_COMBINATIONS:
        raise ValueError(f"Algorithm 1 would solve {m}^{n} = {float(m) ** n:.3g} combinations "
                         f"(limit {MAX_COMBINATIONS}); use method='greedy'")
    combos = _combinations(n, m)
    problem = _batch(tab, combos)
    r, _ = ml(problem)
    score = np.where(np.isfinite(r).all(axis=1), chi2(problem, np.nan_to_num(r)), np.inf)
    alive = np.isfinite(score)
    estimates: list[Estimate] = []
    rows: list[IntArray] = []
    for _ in range(m):
        if not alive.any():
            break
        best = int(np.flatnonzero(alive)[np.argmin(score[alive])])
        estimates.append(finish(tab.problem(combos[best]), r[best], "ml", max_range_m=max_range_m, refuse_vague=True))
        rows.append(combos[best])
        alive &= ~np.any(combos == combos[best][None, :], axis=1)
    return estimates, np.stack(rows) if rows else np.zeros((0, n), dtype=np.intp)
