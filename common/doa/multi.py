"""Further sources in one block: bins the found directions explain are set aside, the rest are searched again.

With two talkers the spectrum of all onset bins is dominated by the louder one; the quieter one's peak is often
lower than the louder one's side lobes or, for a linear array, its floor and ceiling images (measured on the
tuning seeds: the true second peak rose 0.1-1.2 times the first's above the median, spurious ones up to 0.6).
Speech and most everyday sounds are sparse in time and frequency, so each time-frequency bin is mostly one
source's (W-disjoint orthogonality). A bin whose phases match a found direction (steered coherence above
:data:`MASK_COHERENCE`) is that source's; the spectrum of the bins no found direction explains shows the next
source on its own, and the absence of one as a spectrum without a clear peak. Pure numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]
ComplexArray = NDArray[np.complexfloating[Any, Any]]
IntArray = NDArray[np.intp]
#: A bin whose mean steered PHAT pair coherence with a found direction exceeds this is that source's
#: (1: the bin's phases are exactly that plane wave's; 0: unrelated). Measured on the tuning seeds: 0.3 and 0.5
#: set aside the found source equally well, 0.5 keeps more of the other's bins.
MASK_COHERENCE = 0.5


def steered_coherence(
    spec: ComplexArray, pairs: IntArray, freqs_hz: FloatArray, tdoa_s: FloatArray, t_idx: IntArray, f_idx: IntArray
) -> FloatArray:
    """Largest mean PHAT pair coherence of some bins with any of a few directions, shape (n_bins_given,).

    Parameters
    ----------
    spec : ndarray, shape (n_mics, n_frames, n_bins), complex
        Band STFT.
    pairs : ndarray, shape (n_pairs, 2)
        Mic pairs (:func:`common.doa.srp.mic_pairs`).
    freqs_hz : ndarray, shape (n_bins,)
        Frequencies of the band's bins, Hz.
    tdoa_s : ndarray, shape (n_pairs, n_dirs)
        Pair time differences of the directions (:func:`common.doa.srp.pair_tdoa_s`), s.
    t_idx, f_idx : ndarray, shape (n,)
        Frame and bin index of every bin to test.

    Returns
    -------
    ndarray, shape (n,)
        ``max_d mean_p Re(X_i X_j^* / |X_i X_j| exp(-2j pi f tau_p(d)))`` in [-1, 1].
    """
    x = spec[:, t_idx, f_idx]
    x = x / np.maximum(np.abs(x), x.real.dtype.type(1e-12))
    cross = x[pairs[:, 0]] * np.conj(x[pairs[:, 1]])  # (P, n)
    phase = -2.0 * np.pi * freqs_hz[f_idx][None, None, :] * tdoa_s.T[:, :, None]  # (D, P, n)
    coherence = (cross.real * np.cos(phase) - cross.imag * np.sin(phase)).mean(axis=1)  # Re(c e^{j phase})
    return np.asarray(coherence.max(axis=0))


def residual_weights(
    spec: ComplexArray, weights: FloatArray, pairs: IntArray, freqs_hz: FloatArray, tdoa_s: FloatArray
) -> FloatArray:
    """``weights`` (n_frames, n_bins) with the bins that the directions of ``tdoa_s`` explain set to zero."""
    t_idx, f_idx = np.nonzero(weights)
    out = np.array(weights, copy=True)
    if t_idx.size:
        explained = steered_coherence(spec, pairs, freqs_hz, tdoa_s, t_idx, f_idx) > MASK_COHERENCE
        out[t_idx[explained], f_idx[explained]] = 0.0
    return out
