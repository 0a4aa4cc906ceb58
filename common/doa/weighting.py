"""Time-frequency bin weighting that favours the direct sound in reverberant rooms. Pure numpy.

In a room the steady-state sound field a few metres from a source is mostly reverberation (at RT60 0.4 s in a
6 x 5 x 3 m room the critical distance is about 0.85 m), and early floor/ceiling reflections pull every
bearing toward broadside. Reverberation is a smoothed, delayed copy of what the source emitted, so a bin whose
power *rises* above the decaying memory of its own recent past is one where fresh direct sound dominates
(precedence effect). :func:`onset_weights` keeps exactly those bins, and only where they stand above the noise
floor; the rest of the block is ignored by the spatial spectrum.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
BoolArray = NDArray[np.bool_]


def bin_power(spec: NDArray[np.complexfloating[Any, Any]]) -> FloatArray:
    """Power of every time-frequency bin averaged over mics, shape (n_frames, n_bins)."""
    mag = np.abs(spec)
    mag *= mag
    return np.asarray(np.mean(mag, axis=0))


def noise_floor(power: FloatArray, percentile: float = 10.0, stride: int = 1) -> FloatArray:
    """Per-bin noise power, shape (n_bins,): a low percentile over the block's frames (floored at 1e-20).

    ``np.percentile(power[::stride], percentile, axis=0)`` (linear interpolation), by a partial sort of each
    bin's frames, several times cheaper. ``stride > 1`` sorts every stride-th frame only (measured: at
    RT60 0.4 s, 0 dB, stride 2 changed single outliers enough to move the mean either way, so the processor
    keeps every frame).
    """
    power = power[::stride]
    n = power.shape[0]
    pos = (n - 1) * percentile / 100.0
    lo = int(np.floor(pos))
    hi = min(lo + 1, n - 1)
    part = np.partition(power.T, (lo, hi), axis=1)
    frac = power.dtype.type(pos - lo)
    floor = part[:, lo] + frac * (part[:, hi] - part[:, lo])
    return np.asarray(floor + power.dtype.type(1e-20))


def running_max(values: FloatArray) -> FloatArray:
    """``np.maximum.accumulate(values, axis=0)`` by doubling: log2(n) vectorised steps, faster on (n, m)."""
    out = np.array(values, copy=True)
    shift = 1
    while shift < out.shape[0]:
        np.maximum(out[shift:], out[:-shift].copy(), out=out[shift:])
        shift *= 2
    return out


def decaying_peak_hold(power: FloatArray, decay: float, initial: FloatArray) -> FloatArray:
    """Memory of past power per bin, shape (n_frames, n_bins), *before* each frame.

    ``hold[t] = max(initial * decay**t, max_{s<t} power[s] * decay**(t-1-s))``, computed without a Python loop
    in the log domain (a running maximum of ``log P[s] - s log(decay)``).
    """
    n_frames, dtype = power.shape[0], power.dtype
    log_dec = dtype.type(np.log(decay))
    t = np.arange(n_frames, dtype=dtype)[:, None]
    logp = np.log(np.maximum(power, dtype.type(1e-30))) - t * log_dec
    past = running_max(logp)
    hold_log = np.empty_like(logp)
    hold_log[0] = -np.inf  # strictly before t
    hold_log[1:] = past[:-1] + (t[1:] - 1) * log_dec
    np.maximum(hold_log, np.log(np.asarray(initial, dtype))[None, :] + t * log_dec, out=hold_log)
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
    return weights.astype(power.dtype), np.asarray(final)
