"""Peak picking on a direction grid, with sub-grid refinement. Pure numpy."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from doanet.common.doa.grid import DirectionGrid
from doanet.common.geometry import direction_from_angles, unit_vector

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
Scorer = Callable[[FloatArray], FloatArray]
#: Successive local-search scales, in grid steps: each zooms in five-fold around the previous optimum.
ZOOMS = (1.0, 0.2, 0.04)


def local_maxima(spectrum: FloatArray, wraps: bool) -> NDArray[np.intp]:
    """Flat indices of grid points not lower than any of their 8 neighbours, shape (n_peaks,).

    ``spectrum`` has shape (n_el, n_az); azimuth wraps around when ``wraps``, elevation never does.
    """
    if spectrum.shape[0] == 1:
        return _local_maxima_1d(spectrum[0], wraps)
    padded = np.pad(spectrum, 1, mode="constant", constant_values=-np.inf)
    if wraps:
        padded[1:-1, 0] = spectrum[:, -1]
        padded[1:-1, -1] = spectrum[:, 0]
    n_el, n_az = spectrum.shape
    is_max = np.ones(spectrum.shape, dtype=bool)
    for de in (-1, 0, 1):
        for da in (-1, 0, 1):
            if de or da:
                is_max &= spectrum >= padded[1 + de : 1 + de + n_el, 1 + da : 1 + da + n_az]
    return np.asarray(np.flatnonzero(is_max))


def _local_maxima_1d(values: FloatArray, wraps: bool) -> NDArray[np.intp]:
    """:func:`local_maxima` of a single row (azimuth-only grids): each value against both neighbours."""
    ends = (values[-1], values[0]) if wraps else (-np.inf, -np.inf)
    padded = np.concatenate(([ends[0]], values, [ends[1]]))
    return np.asarray(np.flatnonzero((values >= padded[:-2]) & (values >= padded[2:])))


def select_peaks(
    spectrum: FloatArray, grid: DirectionGrid, max_peaks: int, min_separation_rad: float, min_relative: float
) -> list[tuple[int, int]]:
    """Up to ``max_peaks`` (el_index, az_index) peaks, strongest first.

    A further peak must lie at least ``min_separation_rad`` (great circle) from every chosen one and rise above
    the spectrum's median by at least ``min_relative`` times the strongest peak's rise.
    """
    every = bool(grid.valid.all())  # most grids: no masking, no copies
    spectrum = spectrum if every else np.where(grid.valid, spectrum, -np.inf)
    values = spectrum.ravel()
    flat = local_maxima(spectrum, grid.wraps)
    flat = flat if every else flat[np.isfinite(values[flat])]
    order = flat[np.argsort(values[flat])[::-1]]
    base = median(values if every else spectrum[grid.valid])
    n_az = grid.shape[1]
    peaks = [divmod(i, n_az) for i in order.tolist()]  # (ie, ia)
    ranked = values[order].tolist()
    chosen: list[int] = []  # positions in peaks
    for k, value in enumerate(ranked):
        if len(chosen) == max_peaks:
            break
        if chosen:
            if value - base < min_relative * (ranked[chosen[0]] - base):
                break
            u = _unit(grid, *peaks[k])
            cosines = [sum(a * b for a, b in zip(_unit(grid, *peaks[c]), u, strict=True)) for c in chosen]
            if any(math.acos(min(1.0, max(-1.0, cos))) < min_separation_rad for cos in cosines):
                continue
        chosen.append(k)
    return [peaks[k] for k in chosen]


def _unit(grid: DirectionGrid, ie: int, ia: int) -> tuple[float, float, float]:
    """Unit vector of one grid point, in floats (a few peaks: several times cheaper than numpy)."""
    return unit_vector(float(grid.azimuth_rad[ia]), float(grid.elevation_rad[ie]))


def median(values: FloatArray) -> float:
    """``np.median`` of a 1-D array by one partial sort (several times faster on small grids)."""
    n = values.size
    part = np.partition(values, (n // 2 - (n % 2 == 0), n // 2))
    return float(0.5 * (part[n // 2 - (n % 2 == 0)] + part[n // 2]))


def _parabolic_offset(left: float, centre: float, right: float) -> float:
    """Vertex offset in (-0.5, 0.5) grid steps of the parabola through three samples."""
    denom = left - 2.0 * centre + right
    if denom >= 0.0:
        return 0.0
    return min(0.5, max(-0.5, 0.5 * float(left - right) / float(denom)))


def _local_grid(
    azimuth_rad: float, elevation_rad: float, step_rad: float, el_step_rad: float | None
) -> tuple[FloatArray, FloatArray]:
    """11 x 11 (or 1 x 11 azimuth-only) local (elevation, azimuth) mesh spanning +-1 step around a point."""
    offsets = np.linspace(-1.0, 1.0, 11)
    az = azimuth_rad + offsets * step_rad
    if el_step_rad is None:
        return np.full((1, az.size), elevation_rad), az[None, :]
    el = np.clip(elevation_rad + offsets * el_step_rad, -np.pi / 2, np.pi / 2)
    ee, aa = np.meshgrid(el, az, indexing="ij")
    return ee, aa


def refine_peak(
    scorer: Scorer,
    azimuth_rad: float,
    elevation_rad: float,
    step_rad: float,
    el_step_rad: float | None,
    max_moves: int = 12,
) -> tuple[float, float, float]:
    """Sub-grid peak by local search with the exact scorer, then a parabolic vertex.

    The scorer is evaluated on a local mesh spanning +-1 grid step (11 points per axis); while its maximum
    lies on the mesh border (the grid peak was off along a flat ridge, as with the NAO head's elevation) the
    mesh moves there, at most ``max_moves`` times; then the same at a five-fold finer scale (:data:`ZOOMS`),
    and a parabolic vertex through the best point and its neighbours. ``el_step_rad`` None: azimuth only.
    Returns (azimuth_rad, elevation_rad, score at the refined point).
    """
    az0, el0 = azimuth_rad, elevation_rad
    for zoom in ZOOMS:
        for _ in range(max_moves + 1):
            ee, aa = _local_grid(az0, el0, step_rad * zoom, None if el_step_rad is None else el_step_rad * zoom)
            vals: FloatArray = scorer(direction_from_angles(aa, ee).reshape(-1, 3)).reshape(ee.shape)
            ke, ka = (int(i) for i in np.unravel_index(int(np.argmax(vals)), vals.shape))
            moved = (float(aa[ke, ka]), float(ee[ke, ka])) != (az0, el0)
            az0, el0 = float(aa[ke, ka]), float(ee[ke, ka])
            on_border = ka in (0, vals.shape[1] - 1) or (vals.shape[0] > 1 and ke in (0, vals.shape[0] - 1))
            if not (on_border and moved):
                break
    ka = int(np.clip(ka, 1, vals.shape[1] - 2))
    da = _parabolic_offset(vals[ke, ka - 1], vals[ke, ka], vals[ke, ka + 1])
    best_az = float(aa[ke, ka]) + da * float(aa[0, 1] - aa[0, 0])
    best_el = float(ee[ke, ka])
    if vals.shape[0] > 1:
        ke = int(np.clip(ke, 1, vals.shape[0] - 2))
        de = _parabolic_offset(vals[ke - 1, ka], vals[ke, ka], vals[ke + 1, ka])
        best_el = float(ee[ke, ka]) + de * float(ee[1, 0] - ee[0, 0])
        best_el = float(np.clip(best_el, -np.pi / 2, np.pi / 2))
    score = float(scorer(direction_from_angles(np.array([best_az]), np.array([best_el])))[0])
    return best_az, best_el, score


def refine_on_row(values: FloatArray, index: list[int], wraps: bool) -> list[tuple[float, float]]:
    """Sub-grid offset (grid steps, in [-0.5, 0.5]) and value of peaks of one grid row, for azimuth-only arrays.

    The spatial spectrum is smooth over a grid step and the grid values are the spectrum itself (not an
    approximation of it), so the parabola through a peak and its two grid neighbours gives the vertex
    without evaluating the spectrum anywhere else: measured as accurate as a local search with the exact
    scorer on 1/20-step samples, at RT60 0.2-0.6 s and 0-30 dB. A row that does not wrap is the front
    half-plane of a ``front_back`` array, whose spectrum is mirror-symmetric about its ends (+-90 degrees
    give the same delays), so an end's missing neighbour is its other one. ``values`` (n_az,); ``index``
    the peaks' azimuth indices.
    """
    row = values.tolist()  # a few peaks: Python floats are cheaper than numpy scalars
    n, out = len(row), []
    for k in index:
        if wraps:
            left, right = row[(k - 1) % n], row[(k + 1) % n]
        else:
            left, right = row[k - 1 if k > 0 else 1], row[k + 1 if k < n - 1 else n - 2]
        out.append((_parabolic_offset(left, row[k], right), row[k]))
    return out


def prefer_direct_path(peaks: list[tuple[float, float, float]], score_ratio: float) -> list[tuple[float, float, float]]:
    """Refined (azimuth_rad, elevation_rad, score) peaks, best first, with the direct path of a linear array first.

    A horizontal linear array measures the cone angle about its axis: ``sin(apparent) = sin(az) cos(el)``. The
    specular images of a source in the floor and the ceiling come from its azimuth at elevations of tens of
    degrees, so the array sees them on the same side of broadside as the source but nearer to it, often nearly
    as strong (the image arrives within the same frame as the direct sound). So a peak farther from broadside
    on the same side whose score is at least ``score_ratio`` of the current choice's is taken as the direct
    path instead; the others keep their order. ``peaks`` must be sorted by descending score, azimuths in the
    front half-plane ([-pi/2, pi/2]).
    """
    if not peaks:
        return peaks
    best = peaks[0]
    for peak in peaks[1:]:
        if peak[2] >= score_ratio * best[2] and peak[0] * best[0] > 0 and abs(peak[0]) > abs(best[0]):
            best = peak
    return [best, *(p for p in peaks if p is not best)]
