"""Steered response power with phase transform (SRP-PHAT). Pure numpy.

SRP-PHAT sums, over mic pairs, the PHAT-weighted cross-correlation at the pair's time difference of arrival
for each candidate direction. It is computed here pair by pair: the weighted cross-spectra (:func:`cross_spectra`)
are turned into oversampled generalised cross-correlations with one inverse FFT per pair
(:func:`gcc_lags`) and looked up at every grid direction's TDOA (:func:`srp_from_gcc`), which costs
O(pairs x directions) instead of O(bins x directions x mics^2), also for sub-degree refinement.
The fast path the processor uses computes the same numbers with less work: PHAT cross-spectra only over the
time-frequency bins that carry weight (:func:`sparse_phat_cross_spectra`; onset weighting keeps a few
percent of them), and the GCC only at the lags a pair can physically produce, by one matrix product with a
precomputed cosine/sine table (:func:`lag_table`, :func:`gcc_window`) instead of a long inverse FFT.
:func:`srp_exact` evaluates the same sum directly in the frequency domain (the reference the tests compare to).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from doanet.common.doa.arrays import SPEED_OF_SOUND_M_S, MicArray
from doanet.common.doa.covariance import spatial_covariance

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
ComplexArray = NDArray[np.complexfloating[Any, Any]]
IntArray = NDArray[np.intp]


def mic_pairs(array: MicArray) -> IntArray:
    """All mic pairs (i < j) inside one coherent group, shape (n_pairs, 2)."""
    pairs = [(i, j) for g in array.groups for a, i in enumerate(g) for j in g[a + 1 :]]
    return np.asarray(pairs, dtype=np.intp)


def pair_tdoa_s(array: MicArray, pairs: IntArray, directions: FloatArray) -> FloatArray:
    """Time by which a plane wave from each direction reaches mic i before mic j, shape (n_pairs, n_dirs), s."""
    baseline = array.positions_m[pairs[:, 0]] - array.positions_m[pairs[:, 1]]  # (P, 3)
    return np.asarray(baseline @ np.asarray(directions, float).T / SPEED_OF_SOUND_M_S)


def point_tdoa_s(array: MicArray, pairs: IntArray, points_m: FloatArray) -> FloatArray:
    """Time by which sound from each point reaches mic i before mic j, shape (n_pairs, n_points), s.

    The near-field counterpart of :func:`pair_tdoa_s` (a spherical wave from ``points_m`` (n_points, 3) in the
    sensor frame, m): ``(|p - m_j| - |p - m_i|) / c``, which tends to it as the points recede.
    """
    dist = np.linalg.norm(np.asarray(points_m, float)[None, :, :] - array.positions_m[:, None, :], axis=2)
    return np.asarray((dist[pairs[:, 1]] - dist[pairs[:, 0]]) / SPEED_OF_SOUND_M_S)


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


#: Above this share of weighted bins :func:`sparse_phat_cross_spectra` sums whole frames instead of gathering
#: bins (measured on the Kinect band: the two cost the same at a share of 0.4 for 9 frames, 0.7 for 122).
DENSE_SHARE = 0.5


def sparse_phat_cross_spectra(
    spec: ComplexArray, pairs: IntArray, weights: FloatArray
) -> tuple[ComplexArray, FloatArray]:
    """PHAT cross-spectra from the weighted bins only, and the weight per bin.

    Parameters
    ----------
    spec : ndarray, shape (n_mics, n_frames, n_bins), complex
        Band STFT (not yet PHAT-normalised).
    pairs : ndarray, shape (n_pairs, 2)
        Mic pairs (:func:`mic_pairs`).
    weights : ndarray, shape (n_frames, n_bins)
        Non-negative weight of every time-frequency bin; zeros cost nothing.

    Returns
    -------
    cross : ndarray, shape (n_pairs, n_bins), complex
        ``C_ij(f) = sum_t w X_i X_j^* / (|X_i| |X_j| sum_t w)``: equal to :func:`cross_spectra` of the PHAT
        spectrum; zero for bins without weight.
    bin_weight : ndarray, shape (n_bins,)
        ``sum_t w[t, f]`` (> 0 for the bins that vote).

    Notes
    -----
    When more than :data:`DENSE_SHARE` of the bins carry weight (the whole event gate, when too few bins are
    onsets) the same sums are taken over every bin of the frames that carry any weight, pair by pair.
    """
    voting = weights != 0  # a boolean mask is scanned several times faster
    n = np.count_nonzero(voting)
    if n > DENSE_SHARE * voting.size:
        keep = voting.any(axis=1)
        return _phat_sums(spec[:, keep], pairs, np.asarray(weights)[keep], None)
    n_bins = spec.shape[2]
    t_idx, f_idx = np.divmod(np.flatnonzero(voting), n_bins)
    return _phat_sums(spec[:, t_idx, f_idx], pairs, weights[t_idx, f_idx], f_idx, n_bins)


def _phat_sums(
    x: ComplexArray, pairs: IntArray, w: FloatArray, f_idx: IntArray | None, n_bins: int = 0
) -> tuple[ComplexArray, FloatArray]:
    """:func:`sparse_phat_cross_spectra` of bins ``x`` (M, ...) with weights ``w`` (...).

    ``f_idx`` None: ``x`` is (M, n_frames, n_bins), summed over frames; else ``x`` is (M, n) gathered bins
    and ``f_idx`` (n,) their bin indices, summed per pair and bin by one ``np.add.at`` over every pair's
    products in the spectrum's precision (faster than one call per pair, and than real and imaginary
    ``np.bincount``).
    """
    scale = np.abs(x)
    np.maximum(scale, scale.dtype.type(1e-12), out=scale)
    np.divide(np.sqrt(w, dtype=scale.dtype), scale, out=scale)  # sqrt(w) on both mics: w on each product
    x = x * scale
    conj = x.conj()
    if f_idx is None:  # pair by pair: the (frames, bins) products stay in cache
        sums = np.stack([(x[i] * conj[j]).sum(axis=0) for i, j in pairs.tolist()])
        bin_weight = w.sum(axis=0, dtype=float)
    else:
        sums = np.zeros((pairs.shape[0], n_bins), dtype=x.dtype)
        rows = f_idx + n_bins * np.arange(pairs.shape[0])[:, None]  # (P, n) flat indices into sums
        np.add.at(sums.ravel(), rows.ravel(), (x[pairs[:, 0]] * conj[pairs[:, 1]]).ravel())
        bin_weight = np.bincount(f_idx, w, minlength=n_bins)
    inverse = (1.0 / np.where(bin_weight > 0, bin_weight, 1.0)).astype(scale.dtype)
    return np.asarray(sums * inverse), np.asarray(bin_weight)


def lag_table(freqs_hz: FloatArray, max_lag: float, lag_rate_hz: float) -> tuple[NDArray[np.float32], int]:
    """Cosine/sine table for the GCC at integer lags ``k`` in ``[-max_lag - 2, max_lag + 2]``.

    Returns ``table`` of shape (2 n_bins, n_lags), rows ``cos(2 pi f tau_k)`` and ``sin(2 pi f tau_k)``
    interleaved bin by bin (the order of a complex row's real and imaginary parts in memory) with
    ``tau_k = k / lag_rate_hz``, and the first lag ``k``. Two lags of margin serve cubic interpolation.
    """
    first = -int(np.ceil(max_lag)) - 2
    tau = np.arange(first, -first + 1) / lag_rate_hz
    arg = 2.0 * np.pi * np.asarray(freqs_hz, float)[:, None] * tau[None, :]
    return np.stack([np.cos(arg), np.sin(arg)], axis=1).reshape(-1, tau.size).astype(np.float32), first


def gcc_window(cross: ComplexArray, table: NDArray[np.float32], n_voting: float) -> NDArray[np.float32]:
    """GCC of every pair at the table's lags, shape (n_pairs, n_lags): the numbers of :func:`gcc_lags`.

    ``sum_f Re(C(f) exp(-2j pi f tau_k)) / n_voting = (Re C cos + Im C sin) / n_voting``: one matrix product
    of the cross-spectra, read as interleaved real and imaginary parts (a view), with the :func:`lag_table`.
    """
    parts = np.ascontiguousarray(cross, dtype=np.complex64).view(np.float32)
    return np.asarray((parts @ table) * np.float32(1.0 / max(n_voting, 1.0)))


def cubic_plan(lag_index: FloatArray, n_lags: int) -> tuple[IntArray, FloatArray]:
    """Where and how much each GCC sample counts in the SRP at fractional lags (Catmull-Rom cubic).

    ``lag_index`` (n_pairs, n_dirs) are fractional indices into GCC rows of ``n_lags`` samples (wrapping).
    Returns flat indices into the (n_pairs, n_lags) GCC and their weights, both (4 n_pairs, n_dirs), with the
    ``1 / n_pairs`` of the pair mean folded in: the SRP is ``sum(gcc.ravel()[idx] * coef, axis=0)``. A grid's
    plan is built once; evaluating it is one gather and one weighted sum.
    """
    lo = np.floor(lag_index)
    t = lag_index - lo
    t2, t3 = t * t, t * t * t
    coef = 0.5 * np.stack([-t + 2.0 * t2 - t3, 2.0 - 5.0 * t2 + 3.0 * t3, t + 4.0 * t2 - 3.0 * t3, t3 - t2])
    rows = n_lags * np.arange(lag_index.shape[0])[:, None]
    base = lo.astype(np.intp)
    idx = np.stack([rows + (base + k) % n_lags for k in (-1, 0, 1, 2)])
    n_rows = 4 * lag_index.shape[0]
    return idx.reshape(n_rows, -1), (coef / lag_index.shape[0]).reshape(n_rows, -1)


def srp_lookup(gcc: FloatArray, plan: tuple[IntArray, FloatArray]) -> FloatArray:
    """SRP at the plan's directions (:func:`cubic_plan`), shape (n_dirs,), in [-1, 1]."""
    idx, coef = plan
    return np.asarray(np.einsum("kg,kg->g", gcc.ravel()[idx], coef))


def srp_from_gcc(gcc: FloatArray, lag_index: FloatArray) -> FloatArray:
    """SRP at every direction from pair GCCs by cubic (Catmull-Rom) interpolation, shape (n_dirs,), in [-1, 1].

    ``lag_index`` (n_pairs, n_dirs) is ``tdoa_s * fs * oversample`` (fractional, any sign). With 8-fold
    oversampling the lag step is 1/16 of a period at 8 kHz, where cubic interpolation is accurate to 1e-3.
    The numbers of ``srp_lookup(gcc, cubic_plan(lag_index, n_lags))`` up to rounding, without building the
    plan: four gathers and the cubic in Horner form, cheaper for the few directions of a refinement.
    """
    n_pairs, n_lags = gcc.shape
    lo = np.floor(lag_index)
    t = lag_index - lo
    wrapped = np.concatenate([gcc, gcc[:, :3]], axis=1).ravel()  # rows continued past their end
    first = (lo.astype(np.intp) - 1) % n_lags + (n_lags + 3) * np.arange(n_pairs)[:, None]
    g0, g1, g2, g3 = (wrapped[first + k] for k in range(4))
    cubic = (3.0 * (g1 - g2) + g3 - g0) * t + (2.0 * g0 - 5.0 * g1 + 4.0 * g2 - g3)
    cubic = (cubic * t + (g2 - g0)) * (0.5 * t) + g1
    return np.asarray(cubic.sum(axis=0) * (1.0 / n_pairs))


def srp_exact(cross: ComplexArray, freqs_hz: FloatArray, tdoa_s: FloatArray, bin_weights: FloatArray) -> FloatArray:
    """SRP at a few directions in the frequency domain, shape (n_dirs,), in [-1, 1].

    ``sum_p sum_f w_f Re(C_p(f) exp(-2j pi f tau_p)) / (n_pairs sum_f w_f)``; ``bin_weights`` (n_bins,) is 1
    for bins that vote (the same normalisation as :func:`gcc_lags`).
    """
    phase = np.exp(-2j * np.pi * freqs_hz[None, :, None] * tdoa_s[:, None, :])  # (P, F, G)
    resp = np.real(np.einsum("pf,pfg->g", cross * bin_weights[None, :], phase))
    return np.asarray(resp / (cross.shape[0] * max(float(np.sum(bin_weights)), 1.0)))
