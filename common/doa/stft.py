"""Short-time Fourier transform of multichannel blocks, vectorised over mics and frames. Pure numpy."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def stft(block: FloatArray, nfft: int, hop: int) -> ComplexArray:
    """Hann-windowed STFT of a (n_mics, n_samples) block.

    Parameters
    ----------
    block : ndarray, shape (n_mics, n_samples)
        Real samples, any scale.
    nfft : int
        Frame length in samples (also the FFT length); even.
    hop : int
        Frame advance in samples, ``0 < hop <= nfft``.

    Returns
    -------
    ndarray, shape (n_mics, n_frames, nfft // 2 + 1), complex
        ``n_frames = 1 + (n_samples - nfft) // hop``; samples after the last full frame are ignored. The
        sign convention is numpy's (``X[k] = sum x[n] exp(-2j pi k n / nfft)``), so a signal that arrives
        ``tau`` seconds *earlier* at a mic is multiplied by ``exp(+2j pi f tau)``.
    """
    x = np.asarray(block, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"block must have shape (n_mics, n_samples), got {x.shape}")
    if nfft < 2 or nfft % 2 or not 0 < hop <= nfft:
        raise ValueError(f"need an even nfft >= 2 and 0 < hop <= nfft, got nfft={nfft}, hop={hop}")
    if x.shape[1] < nfft:
        raise ValueError(f"block of {x.shape[1]} samples is shorter than one frame ({nfft})")
    frames = np.lib.stride_tricks.sliding_window_view(x, nfft, axis=1)[:, ::hop, :]
    window = np.hanning(nfft + 1)[:-1]
    return np.fft.rfft(frames * window, axis=-1)


def bin_frequencies_hz(nfft: int, fs_hz: float) -> FloatArray:
    """Centre frequency of every rfft bin, shape (nfft // 2 + 1,), Hz."""
    return np.asarray(np.fft.rfftfreq(nfft, d=1.0 / fs_hz), dtype=float)


def band_bins(nfft: int, fs_hz: float, band_hz: tuple[float, float]) -> NDArray[np.intp]:
    """Indices of the rfft bins whose centre lies in ``[lo, hi]`` Hz; raises if the band holds none."""
    lo, hi = band_hz
    if not 0.0 <= lo < hi:
        raise ValueError(f"band must satisfy 0 <= lo < hi, got {band_hz}")
    freqs = bin_frequencies_hz(nfft, fs_hz)
    idx = np.flatnonzero((freqs >= lo) & (freqs <= hi) & (freqs > 0.0))
    if idx.size == 0:
        raise ValueError(f"band {band_hz} Hz holds no FFT bin at fs={fs_hz} Hz, nfft={nfft}")
    return idx
