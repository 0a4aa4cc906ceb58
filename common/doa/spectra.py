"""Spatial spectra on a direction grid, behind one interface: SRP-PHAT and NormMUSIC. Pure numpy.

A spectrum object is built once per (array, grid, band) and then ``evaluate(spec, weights)`` returns the
values on the grid and a *scorer* that evaluates the very same function at arbitrary directions (for
refinement). Both spectra are normalised to [0, 1]-ish scores: SRP is the mean PHAT pair coherence
([-1, 1]), MUSIC the mean per-bin-normalised pseudo-spectrum ([0, 1]). Coherent groups of mics are processed
separately and their spectra averaged, so phases are never compared across unsynchronised devices.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from doanet.common.doa.arrays import SPEED_OF_SOUND_M_S, MicArray
from doanet.common.doa.covariance import spatial_covariance
from doanet.common.doa.grid import DirectionGrid, steering
from doanet.common.doa.music import narrowband_music, noise_subspace
from doanet.common.doa.srp import (
    cubic_plan,
    gcc_window,
    lag_table,
    mic_pairs,
    pair_tdoa_s,
    point_tdoa_s,
    sparse_phat_cross_spectra,
    srp_from_gcc,
    srp_lookup,
)

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
ComplexArray = NDArray[np.complexfloating[Any, Any]]
Scorer = Callable[[FloatArray], FloatArray]
#: GCC lags per sample: at 8 the lag step is 1/16 of a period at 8 kHz, where cubic interpolation is accurate to
#: 1e-3 of the peak (16 measured no more accurate at RT60 0.2-0.6 s, 0-30 dB, and costs twice the lag table).
GCC_OVERSAMPLE = 8
MAX_STEERING_ENTRIES = 4_000_000  # above this (64 MB) grid steering is computed per call in chunks


class _Config(Protocol):
    @property
    def fs_hz(self) -> int: ...
    @property
    def nfft(self) -> int: ...
    @property
    def max_sources(self) -> int: ...
    @property
    def near_field_ranges_m(self) -> tuple[float, ...]: ...


class SpatialSpectrum(Protocol):
    """What :class:`common.doa.processor.DoaProcessor` needs from a spectrum."""

    def evaluate(self, spec: ComplexArray, weights: FloatArray) -> tuple[FloatArray, Scorer]:
        """Grid values (n_dirs,) and a scorer for (n, 3) unit vectors, from the band STFT and bin weights."""
        ...


def range_resolvable(array: MicArray) -> bool:
    """Whether every coherent group has more independent time differences (mics - 1) than a near source has
    parameters (azimuth, elevation when measured, range): else some near point fits any plane wave's delays
    exactly (measured: the NAO head, 3 differences for 3 parameters, put plane waves up to 6 degrees off)."""
    parameters = 3 if array.measures_elevation else 2
    return all(len(g) - 1 > parameters for g in array.groups)


class SrpSpectrum:
    """SRP-PHAT: sparse PHAT cross-spectra, GCC at the physical lags, looked up at precomputed grid TDOAs.

    Each direction's value is the largest over a plane wave and spherical waves from the config's
    ``near_field_ranges_m``: a 23 cm array's outer pairs see a source 0.5 m away about 40 us off the plane-wave
    delays, several degrees of bearing (measured on the tuning seeds: ranges 0.35-1.5 m cut the Kinect's error
    on sources 0.3-1 m away by two thirds and on sources 1-4 m away by a tenth). Only for arrays that can tell
    range from bearing (:func:`range_resolvable`).
    """

    def __init__(self, array: MicArray, grid: DirectionGrid, freqs_hz: FloatArray, bins: NDArray[np.intp],
                 cfg: _Config) -> None:
        self.array, self.bins, self.nfft, self.fs_hz = array, bins, cfg.nfft, cfg.fs_hz
        self.pairs = mic_pairs(array)
        self.lag_rate_hz = float(cfg.fs_hz * GCC_OVERSAMPLE)
        self.ranges_m = tuple(cfg.near_field_ranges_m) if range_resolvable(array) else ()
        directions = grid.directions()
        self.lag_index = pair_tdoa_s(array, self.pairs, directions) * self.lag_rate_hz
        baselines = array.positions_m[self.pairs[:, 0]] - array.positions_m[self.pairs[:, 1]]
        max_lag = float(np.max(np.linalg.norm(baselines, axis=1))) / SPEED_OF_SOUND_M_S * self.lag_rate_hz
        self.table, self.first_lag = lag_table(freqs_hz, max_lag, self.lag_rate_hz)
        self.grid_plan = cubic_plan(self.lag_index - self.first_lag, self.table.shape[1])
        self.near_plans = [cubic_plan(self._near_lags(r * directions), self.table.shape[1]) for r in self.ranges_m]
        #: (n_pairs, 3): a direction's lag index into the GCC window is ``lags_per_m @ u - first_lag``.
        self.lags_per_m = baselines * (self.lag_rate_hz / SPEED_OF_SOUND_M_S)

    def _near_lags(self, points_m: FloatArray) -> FloatArray:
        """Lag indices into the GCC window of spherical waves from points (n, 3) in the sensor frame (a source's
        range and bearing are from the sensor's origin, as the bearings reported), shape (n_pairs, n)."""
        return point_tdoa_s(self.array, self.pairs, points_m) * self.lag_rate_hz - self.first_lag

    def evaluate(self, spec: ComplexArray, weights: FloatArray) -> tuple[FloatArray, Scorer]:
        cross, bin_weight = sparse_phat_cross_spectra(spec, self.pairs, weights)
        gcc = gcc_window(cross, self.table, float(np.count_nonzero(bin_weight)))

        def scorer(directions: FloatArray) -> FloatArray:
            out = srp_from_gcc(gcc, self.lags_per_m @ directions.T - self.first_lag)
            for r in self.ranges_m:
                out = np.maximum(out, srp_from_gcc(gcc, self._near_lags(r * directions)))
            return out

        values = srp_lookup(gcc, self.grid_plan)
        for plan in self.near_plans:
            np.maximum(values, srp_lookup(gcc, plan), out=values)
        return values, scorer


class MusicSpectrum:
    """NormMUSIC per coherent group; grid steering cached when it fits in memory."""

    def __init__(self, array: MicArray, grid: DirectionGrid, freqs_hz: FloatArray, bins: NDArray[np.intp],
                 cfg: _Config) -> None:
        self.array, self.freqs_hz = array, freqs_hz
        self.directions = grid.directions()
        self.groups = [np.asarray(g) for g in array.groups]
        self.n_sources = [min(cfg.max_sources, len(g) - 1) for g in self.groups]
        size = freqs_hz.size * self.directions.shape[0] * array.n_mics
        self.cached = (
            [steering(array.positions_m[g], freqs_hz, self.directions) for g in self.groups]
            if size <= MAX_STEERING_ENTRIES else None
        )

    def _narrow(self, k: int, en: ComplexArray, directions: FloatArray, use_cache: bool) -> FloatArray:
        if use_cache and self.cached is not None:
            return narrowband_music(en, self.cached[k])
        pos = self.array.positions_m[self.groups[k]]
        chunk = max(1, MAX_STEERING_ENTRIES // (self.freqs_hz.size * len(self.groups[k])))
        parts = [narrowband_music(en, steering(pos, self.freqs_hz, directions[i : i + chunk]))
                 for i in range(0, directions.shape[0], chunk)]
        return np.concatenate(parts, axis=1)

    def evaluate(self, spec: ComplexArray, weights: FloatArray) -> tuple[FloatArray, Scorer]:
        voting = (weights.sum(axis=0) > 0).astype(float)
        keep = weights.any(axis=1)
        total = max(float(voting.sum()), 1.0) * len(self.groups)
        subspaces, scales = [], []
        values = np.zeros(self.directions.shape[0])
        for k, g in enumerate(self.groups):
            en = noise_subspace(spatial_covariance(spec[np.ix_(g, keep)], weights[keep]), self.n_sources[k])
            narrow = self._narrow(k, en, self.directions, use_cache=True)
            scale = voting / narrow.max(axis=1) / total  # per-bin normalisation, fixed by the grid
            values += scale @ narrow
            subspaces.append(en)
            scales.append(scale)

        def scorer(directions: FloatArray) -> FloatArray:
            out = np.zeros(directions.shape[0])
            for k in range(len(self.groups)):
                out += scales[k] @ self._narrow(k, subspaces[k], directions, use_cache=False)
            return out

        return values, scorer


def srp_spectrum_for(array: MicArray, grid: DirectionGrid, freqs_hz: FloatArray, bins: NDArray[np.intp],
                     cfg: _Config) -> SpatialSpectrum:
    """SRP-PHAT spectrum for an array, grid and band."""
    return SrpSpectrum(array, grid, freqs_hz, bins, cfg)


def music_spectrum_for(array: MicArray, grid: DirectionGrid, freqs_hz: FloatArray, bins: NDArray[np.intp],
                       cfg: _Config) -> SpatialSpectrum:
    """NormMUSIC spectrum for an array, grid and band."""
    return MusicSpectrum(array, grid, freqs_hz, bins, cfg)
