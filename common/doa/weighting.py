"""Time-frequency bin weighting that favours the direct sound in reverberant rooms. Pure numpy.

In a room the steady-state sound field a few metres from a source is mostly reverberation (at RT60 0.4 s in a
6 x 5 x 3 m room the critical distance is about 0.85 m), and early floor/ceiling reflections pull every
bearing toward broadside. Reverberation is a smoothed, delayed copy of what the source emitted, so a bin whose
power *rises* above the decaying memory of its own recent past is one where fresh direct sound dominates
(precedence effect). :func:`onset_weights` keeps exactly those bins, and only where they stand above the noise
floor; the rest of the block is ignored by the spatial spectrum.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def bin_power(spec: NDArray[np.complex128]) -> FloatArray:
    """Power of every time-frequency bin averaged over mics, shape (n_frames, n_bins)."""
    return np.asarray(np.mean(spec.real**2 + spec.imag**2, axis=0))


def noise_floor(power: FloatArray, percentile: float = 10.0) -> FloatArray:
    """Per-bin noise power, shape (n_bins,): a low percentile over the block's frames (floored at 1e-20)."""
    return np.asarray(np.percentile(power, percentile, axis=0) + 1e-20)


def decaying_peak_hold(power: FloatArray, decay: float, initial: FloatArray) -> FloatArray:
    """Memory of past power per bin, shape (n_frames, n_bins), *before* each frame.

    ``hold[t] = max(initial * decay**t, max_{s<t} power[s] * decay**(t-1-s))``, computed without a Python loop
    in the log domain (a running maximum of ``log P[s] - s log(decay)``).
    """
    n_frames = power.shape[0]
    log_dec = np.log(decay)
    t = np.arange(n_frames, dtype=float)[:, None]
    logp = np.log(np.maximum(power, 1e-30)) - t * log_dec
    past = np.maximum.accumulate(logp, axis=0)
    shifted = np.vstack([np.full((1, power.shape[1]), -np.inf), past[:-1]])  # strictly before t
    hold_log = np.maximum(np.log(initial)[None, :] + t * log_dec, shifted + (t - 1.0) * log_dec)
    return np.asarray(np.exp(hold_log))


def onset_weights(
    power: FloatArray,
    floor: FloatArray,
    decay: float = 0.8,
    onset_ratio: float = 2.0,
    snr_ratio: float = 2.0,
    initial_hold: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Binary direct-path weights for every time-frequency bin.

    Parameters
    ----------
    power : ndarray, shape (n_frames, n_bins)
        Bin power (:func:`bin_power`).
    floor : ndarray, shape (n_bins,)
        Noise power per bin (:func:`noise_floor`).
    decay : float
        Per-frame decay of the peak-hold memory, in (0, 1): 0.8 is -0.97 dB per frame (-120 dB/s at an 8 ms
        hop); tuned on simulated rooms with ``benchmarks/doa_accuracy.py``.
    onset_ratio : float
        A bin is an onset when ``power > onset_ratio * (hold + floor)``.
    snr_ratio : float
        ... and when ``power > snr_ratio * floor``.
    initial_hold : ndarray, shape (n_bins,), optional
        Memory carried from the previous block (default: the noise floor).

    Returns
    -------
    weights : ndarray, shape (n_frames, n_bins)
        1.0 for direct-path-dominant bins, else 0.0.
    final_hold : ndarray, shape (n_bins,)
        Memory after the last frame, to pass as ``initial_hold`` for the next block.
    """
    if not 0.0 < decay < 1.0:
        raise ValueError(f"decay must be in (0, 1), got {decay}")
    init = floor if initial_hold is None else np.maximum(initial_hold, 1e-30)
    hold = decaying_peak_hold(power, decay, init)
    weights = (power > onset_ratio * (hold + floor[None, :])) & (power > snr_ratio * floor[None, :])
    final = np.maximum(hold[-1] * decay, power[-1])
    return weights.astype(float), np.asarray(final)
