"""Short-time Fourier transform of multichannel blocks, vectorised over mics and frames. Pure numpy/scipy.

Single precision by default: the DOA cores never need more than float32's 24-bit mantissa (audio is at most
24-bit), and every later stage runs twice as fast on half the memory.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import scipy.fft
from numpy.typing import DTypeLike, NDArray

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
ComplexArray = NDArray[np.complexfloating[Any, Any]]


@lru_cache(maxsize=8)
def hann(nfft: int, dtype: str = "float32") -> NDArray[np.floating]:
    """Periodic Hann window of ``nfft`` samples (read-only, cached)."""
    window = np.hanning(nfft + 1)[:-1].astype(dtype)
    window.flags.writeable = False
    return window


def stft(block: FloatArray, nfft: int, hop: int, dtype: DTypeLike = np.float32) -> ComplexArray:
    """Hann-windowed STFT of a (n_mics, n_samples) block.

    Parameters
    ----------
    block : ndarray, shape (n_mics, n_samples)
        Real samples, any scale.
    nfft : int
        Frame length in samples (also the FFT length); even.
    hop : int
        Frame advance in samples, ``0 < hop <= nfft``.
    dtype : float32 or float64
        Precision of the transform (complex64 or complex128 out); the block is cast as it is cut into frames.

    Returns
    -------
    ndarray, shape (n_mics, n_frames, nfft // 2 + 1), complex64 (complex128 for float64)
        ``n_frames = 1 + (n_samples - nfft) // hop``; samples after the last full frame are ignored. The
        sign convention is numpy's (``X[k] = sum x[n] exp(-2j pi k n / nfft)``), so a signal that arrives
        ``tau`` seconds *earlier* at a mic is multiplied by ``exp(+2j pi f tau)``.
    """
    x = np.asarray(block)
    if x.ndim != 2:
        raise ValueError(f"block must have shape (n_mics, n_samples), got {x.shape}")
    if nfft < 2 or nfft % 2 or not 0 < hop <= nfft:
        raise ValueError(f"need an even nfft >= 2 and 0 < hop <= nfft, got nfft={nfft}, hop={hop}")
    if x.shape[1] < nfft:
        raise ValueError(f"block of {x.shape[1]} samples is shorter than one frame ({nfft})")
    n_frames = 1 + (x.shape[1] - nfft) // hop
    mic_step, sample_step = x.strides  # frame t of mic m starts at sample t * hop: overlapping views
    shape, strides = (x.shape[0], n_frames, nfft), (mic_step, hop * sample_step, sample_step)
    frames = np.lib.stride_tricks.as_strided(x, shape, strides, writeable=False).astype(dtype)  # cast as copied
    frames *= _window_rows(nfft, n_frames, frames.dtype.name)  # in place, every mic at once
    return np.asarray(scipy.fft.rfft(frames, axis=-1, overwrite_x=True))


@lru_cache(maxsize=8)
def _window_rows(nfft: int, n_frames: int, dtype: str) -> NDArray[np.floating]:
    """:func:`hann` repeated for every frame, shape (n_frames, nfft) (read-only, cached).

    Multiplying the frames by this contiguous block is a third faster than broadcasting one window row.
    """
    rows = np.ascontiguousarray(np.broadcast_to(hann(nfft, dtype), (n_frames, nfft)))
    rows.flags.writeable = False
    return rows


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


def as_slice(bins: NDArray[np.intp]) -> slice:
    """The contiguous run of bin indices as a slice (a view, not a copy, when indexing); raises if not one."""
    lo, hi = int(bins[0]), int(bins[-1]) + 1
    if bins.size != hi - lo or np.any(np.diff(bins) != 1):
        raise ValueError("bins are not one contiguous run")
    return slice(lo, hi)
