"""Steered response power with phase transform (SRP-PHAT). Pure numpy.

SRP-PHAT sums, over mic pairs, the PHAT-weighted cross-correlation at the pair's time difference of arrival
for each candidate direction. It is computed here pair by pair: the weighted cross-spectra (:func:`cross_spectra`)
are turned into oversampled generalised cross-correlations with one inverse FFT per pair
(:func:`gcc_lags`) and looked up at every grid direction's TDOA (:func:`srp_from_gcc`), which costs
O(pairs x directions) instead of O(bins x directions x mics^2), also for sub-degree refinement.
:func:`srp_exact` evaluates the same sum directly in the frequency domain (the reference the tests compare to).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from common.doa.arrays import SPEED_OF_SOUND_M_S, MicArray
from common.doa.covariance import spatial_covariance

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
IntArray = NDArray[np.intp]


def mic_pairs(array: MicArray) -> IntArray:
    """All mic pairs (i < j) inside one coherent group, shape (n_pairs, 2)."""
    pairs = [(i, j) for g in array.groups for a, i in enumerate(g) for j in g[a + 1 :]]
    return np.asarray(pairs, dtype=np.intp)


def pair_tdoa_s(array: MicArray, pairs: IntArray, directions: FloatArray) -> FloatArray:
    """Time by which a plane wave from each direction reaches mic i before mic j, shape (n_pairs, n_dirs), s."""
    baseline = array.positions_m[pairs[:, 0]] - array.positions_m[pairs[:, 1]]  # (P, 3)
    return np.asarray(baseline @ np.asarray(directions, float).T / SPEED_OF_SOUND_M_S)


def cross_spectra(spec_phat: ComplexArray, pairs: IntArray, weights: FloatArray | None = None) -> ComplexArray:
    """Weighted mean PHAT cross-spectra ``C_ij(f) = sum_t w X_i X_j^* / sum_t w``, shape (n_pairs, n_bins).

    ``spec_phat`` has shape (n_mics, n_frames, n_bins) and unit modulus; ``weights`` (n_frames, n_bins).
    Bins whose weights are all zero get a zero cross-spectrum (they do not vote). Frames without any weight
    are dropped first, and the sum is one batched matrix product per bin.
    """
    if weights is not None:
        keep = np.asarray(weights).any(axis=1)
        spec_phat, weights = spec_phat[:, keep], np.asarray(weights)[keep]
    cov = spatial_covariance(spec_phat, weights)  # (F, M, M)
    return np.asarray(cov[:, pairs[:, 0], pairs[:, 1]].T)


def gcc_lags(cross: ComplexArray, bins: IntArray, nfft: int, oversample: int, n_voting: int) -> FloatArray:
    """Generalised cross-correlation of every pair, shape (n_pairs, nfft * oversample).

    Entry ``k`` holds ``sum_f Re(C(f) exp(-2j pi f tau)) / n_voting`` at ``tau = k / (fs * oversample)``
    (negative lags wrap to the end): zero-padding the spectrum interpolates the correlation. ``bins`` are the
    rfft indices (at ``nfft``) of the columns of ``cross``; ``n_voting`` is the number of bins that vote, so a
    perfectly coherent pair peaks at 1.
    """
    n = nfft * oversample
    full = np.zeros((cross.shape[0], n // 2 + 1), dtype=complex)
    full[:, bins] = np.conj(cross)
    return np.asarray(np.fft.irfft(full, n=n, axis=1) * (n / (2.0 * max(n_voting, 1))))


def srp_from_gcc(gcc: FloatArray, lag_index: FloatArray) -> FloatArray:
    """SRP at every direction from pair GCCs by cubic (Catmull-Rom) interpolation, shape (n_dirs,), in [-1, 1].

    ``lag_index`` (n_pairs, n_dirs) is ``tdoa_s * fs * oversample`` (fractional, any sign). With 16-fold
    oversampling the lag step is 1/32 of a period at 8 kHz, where cubic interpolation is accurate to ~1e-4.
    """
    n = gcc.shape[1]
    lo = np.floor(lag_index)
    t = lag_index - lo
    base = lo.astype(np.intp)
    rows = np.arange(gcc.shape[0])[:, None]
    p0, p1, p2, p3 = (gcc[rows, (base + k) % n] for k in (-1, 0, 1, 2))
    vals = p1 + 0.5 * t * (p2 - p0 + t * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + t * (3.0 * (p1 - p2) + p3 - p0)))
    return np.asarray(vals.mean(axis=0))


def srp_exact(cross: ComplexArray, freqs_hz: FloatArray, tdoa_s: FloatArray, bin_weights: FloatArray) -> FloatArray:
    """SRP at a few directions in the frequency domain, shape (n_dirs,), in [-1, 1].

    ``sum_p sum_f w_f Re(C_p(f) exp(-2j pi f tau_p)) / (n_pairs sum_f w_f)``; ``bin_weights`` (n_bins,) is 1
    for bins that vote (the same normalisation as :func:`gcc_lags`).
    """
    phase = np.exp(-2j * np.pi * freqs_hz[None, :, None] * tdoa_s[:, None, :])  # (P, F, G)
    resp = np.real(np.einsum("pf,pfg->g", cross * bin_weights[None, :], phase))
    return np.asarray(resp / (cross.shape[0] * max(float(np.sum(bin_weights)), 1.0)))
