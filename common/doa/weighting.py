"""Time-frequency bin weighting that favours the direct sound in reverberant rooms. Pure numpy.

In a room the steady-state sound field a few metres from a source is mostly reverberation (at RT60 0.4 s in a
6 x 5 x 3 m room the critical distance is about 0.85 m), and early floor/ceiling reflections pull every
bearing toward broadside. Reverberation is a smoothed, delayed copy of what the source emitted, so a bin whose
power *rises* above the decaying memory of its own recent past is one where fresh direct sound dominates
(precedence effect). :func:`onset_weights` keeps exactly those bins, and only where they stand above the noise
(:func:`noise_power`); the rest of the block is ignored by the spatial spectrum. Both tests are made on the
power *above the noise*, so that at low SNR the noise's own fluctuations neither raise the memory nor pass as
onsets.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import gammaincinv

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
BoolArray = NDArray[np.bool_]


def bin_power(spec: NDArray[np.complexfloating[Any, Any]]) -> FloatArray:
    """Power of every time-frequency bin averaged over mics, shape (n_frames, n_bins).

    ``spec`` (n_mics, n_frames, n_bins) is read as interleaved real and imaginary parts (a view, no copy):
    one sum of squares over mics, then re^2 + im^2: twice as fast as ``np.abs`` and a mean.
    """
    if spec.strides[-1] != spec.itemsize:
        spec = np.ascontiguousarray(spec)
    parts = spec.view(spec.real.dtype)  # (M, T, 2F): re, im, re, im, ...
    squares = np.einsum("mtk,mtk->tk", parts, parts).reshape(*spec.shape[1:], 2)
    power = np.add(squares[..., 0], squares[..., 1])
    power *= power.dtype.type(1.0 / spec.shape[0])
    return np.asarray(power)


def noise_floor(power: FloatArray, percentile: float = 10.0, stride: int = 1) -> FloatArray:
    """Per-bin noise power, shape (n_bins,): a low percentile over the block's frames (floored at 1e-20).

    ``np.percentile(power[::stride], percentile, axis=0)`` (linear interpolation), by sorting each bin's
    frames as one contiguous row: numpy's vectorised sort is several times faster than ``np.percentile``
    and than a two-point ``np.partition`` on these sizes. ``stride > 1`` sorts every stride-th frame only
    (measured: at RT60 0.4 s, 0 dB, stride 2 changed single outliers enough to move the mean either way, so
    the processor keeps every frame).
    """
    power = power[::stride]
    n = power.shape[0]
    pos = (n - 1) * percentile / 100.0
    lo = int(np.floor(pos))
    hi = min(lo + 1, n - 1)
    rows = np.sort(np.ascontiguousarray(power.T), axis=1)  # (n_bins, n_frames)
    frac = power.dtype.type(pos - lo)
    floor = rows[:, lo] + frac * (rows[:, hi] - rows[:, lo])
    return np.asarray(floor + power.dtype.type(1e-20))


@lru_cache(maxsize=32)
def percentile_bias(n_mics: int, percentile: float) -> float:
    """The ``percentile`` of white noise's bin power (:func:`bin_power` of ``n_mics`` mics) over its mean.

    Each mic's bin power of complex Gaussian noise is exponential, so their mean over ``n_mics`` mics is
    Gamma(``n_mics``) distributed: its 10th percentile is 0.49 of the mean for 4 mics, 0.60 for 6.
    """
    return float(gammaincinv(n_mics, percentile / 100.0) / n_mics)


def noise_power(power: FloatArray, n_mics: int, percentile: float = 10.0) -> FloatArray:
    """Mean noise power per bin, shape (n_bins,): a low percentile over frames, corrected for its bias.

    The quietest frames of a bin are noise, and their ``percentile`` underestimates its mean by
    :func:`percentile_bias` (white noise, independent mics); dividing by it gives the mean, which is what the
    onset and SNR tests of :func:`onset_weights` compare with. The percentile of a short block is near its
    minimum: the processor carries the estimate over a stream (:class:`common.doa.processor.StreamState`).
    """
    return np.asarray(noise_floor(power, percentile) * power.dtype.type(1.0 / percentile_bias(n_mics, percentile)))


def running_max(values: FloatArray, overwrite: bool = False) -> FloatArray:
    """``np.maximum.accumulate(values, axis=0)`` by doubling: log2(n) vectorised steps, faster on (n, m).

    Each step reads one buffer and writes the other, so no step needs a copy against overlap; ``overwrite``
    lets ``values`` be one of the two.
    """
    src = values if overwrite else np.array(values, copy=True)
    dst = np.empty_like(src)
    shift = 1
    while shift < src.shape[0]:
        dst[:shift] = src[:shift]
        np.maximum(src[shift:], src[:-shift], out=dst[shift:])
        src, dst = dst, src
        shift *= 2
    return src


#: Largest gain ``decay**-t`` :func:`decaying_peak_hold` applies to a power in single precision (3.4e38 max):
#: leaves room for powers up to 1e18 (int16-scaled samples give at most ~1e14).
MAX_HOLD_GAIN = 1e20


def decaying_peak_hold(power: FloatArray, decay: float, initial: FloatArray) -> FloatArray:
    """Memory of past power per bin, shape (n_frames, n_bins), *before* each frame.

    ``hold[t] = max(initial * decay**t, max_{s<t} power[s] * decay**(t-1-s))``, computed without a Python loop
    over frames: ``hold[t] = decay**t * max(initial, max_{s<t} power[s] * decay**-(s+1))``, a running maximum
    of gain-scaled powers. The gains grow without bound, so the frames are taken in runs short enough that
    no gain exceeds :data:`MAX_HOLD_GAIN` (one run for a 1 s block at decay 0.8), each starting from the
    memory the previous one left.
    """
    n_frames, dtype = power.shape[0], power.dtype
    run = max(1, int(np.log(MAX_HOLD_GAIN) / -np.log(decay)))
    hold = np.empty_like(power)
    memory = np.asarray(initial, dtype)
    for start in range(0, n_frames, run):
        p, out = power[start : start + run], hold[start : start + run]
        rise, fall = _hold_gains(decay, p.shape, dtype)
        scaled = np.empty_like(p)  # row t: initial, then power[s] * decay**-(s+1) for s < t
        scaled[0] = memory
        np.multiply(p[:-1], rise, out=scaled[1:])
        np.multiply(running_max(scaled, overwrite=True), fall, out=out)
        memory = np.maximum(out[-1] * dtype.type(decay), p[-1])
    return hold


@lru_cache(maxsize=16)
def _hold_gains(decay: float, shape: tuple[int, int], dtype: np.dtype[Any]) -> tuple[FloatArray, FloatArray]:
    """``decay**-t`` for frames t = 1..n-1 and ``decay**t`` for t = 0..n-1, every bin (read-only, cached).

    Full (frames, bins) blocks rather than columns: multiplying by a contiguous block is about twice as fast
    as broadcasting a column.
    """
    t = np.arange(shape[0], dtype=float)[:, None]
    rise = np.ascontiguousarray(np.broadcast_to((decay ** -t[1:]).astype(dtype), (shape[0] - 1, shape[1])))
    fall = np.ascontiguousarray(np.broadcast_to((decay**t).astype(dtype), shape))
    rise.flags.writeable = fall.flags.writeable = False
    return rise, fall


def onset_weights(
    power: FloatArray,
    noise: FloatArray,
    decay: float = 0.7,
    onset_ratio: float = 2.5,
    snr_ratio: float = 3.0,
    initial_hold: FloatArray | None = None,
    full_ratio: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Direct-path weights for every time-frequency bin: onsets only, the steepest rises in full.

    Parameters
    ----------
    power : ndarray, shape (n_frames, n_bins)
        Bin power (:func:`bin_power`).
    noise : ndarray, shape (n_bins,)
        Mean noise power per bin (:func:`noise_power`).
    decay : float
        Per-frame decay of the peak-hold memory, in (0, 1): 0.7 is -1.5 dB per frame (-190 dB/s at an 8 ms
        hop); tuned with ``onset_ratio`` and ``snr_ratio`` on simulated rooms (``benchmarks/doa_accuracy.py``,
        two independent sets of trials).
    onset_ratio : float
        A bin is an onset when its power above the noise, ``power - noise``, exceeds ``onset_ratio`` times the
        decaying memory of the earlier frames' power above the noise ...
    snr_ratio : float
        ... and when ``power > snr_ratio * noise``.
    initial_hold : ndarray, shape (n_bins,), optional
        Memory carried from the previous block (default: none, the block starts a stream).
    full_ratio : float, optional
        An onset bin weighs ``min(1, rise / full_ratio)``, ``rise`` its power above the noise over the memory:
        the first frame of a rise holds the direct sound alone, the next ones (a 32 ms frame fills over four
        8 ms hops) also the floor and ceiling images that arrive 2-6 ms later and pull a horizontal array's
        bearing toward broadside. Default (None or <= ``onset_ratio``): every onset weighs 1.

    Returns
    -------
    weights : ndarray, shape (n_frames, n_bins)
        In (0, 1] for direct-path-dominant bins, else 0.0.
    final_hold : ndarray, shape (n_bins,)
        Memory after the last frame, to pass as ``initial_hold`` for the next block.
    """
    if not 0.0 < decay < 1.0:
        raise ValueError(f"decay must be in (0, 1), got {decay}")
    tiny = power.dtype.type(1e-30)
    above = power - noise[None, :]
    excess = np.maximum(above, tiny)
    init = np.full(noise.shape, tiny) if initial_hold is None else np.maximum(initial_hold, tiny)
    hold = decaying_peak_hold(excess, decay, init)
    final = np.maximum(hold[-1] * decay, excess[-1])
    soft = None
    if full_ratio is not None and full_ratio > onset_ratio:
        soft = np.minimum(excess / (hold * power.dtype.type(full_ratio)), power.dtype.type(1.0))
    # hold becomes, in place, one threshold on power - noise for both tests: onset_ratio * hold, and
    # (snr_ratio - 1) * noise (power > snr_ratio * noise).
    hold *= onset_ratio
    np.maximum(hold, ((snr_ratio - 1.0) * noise).astype(power.dtype), out=hold)
    onsets = np.greater(above, hold)
    return (onsets.astype(power.dtype) if soft is None else np.where(onsets, soft, 0).astype(power.dtype),
            np.asarray(final))


def later_in_run(weights: FloatArray, run_weight: float) -> FloatArray:
    """``weights`` (n_frames, n_bins) with every onset bin whose previous frame's bin is also an onset scaled
    by ``run_weight`` (in place; returned).

    Precedence: a frame advances by a quarter of its length, so a sound's onset is an onset in up to four
    frames of each bin. The first holds the start of the sound, the later ones also the floor and ceiling
    images that arrive 2-6 ms after it (and that the graded weights still count fully when the sound keeps
    rising, as a clap's does: its first frame sees it through the window's edge). Measured on the tuning
    seeds 4 and 5 (``benchmarks/doa_tuning.py``, Kinect, RT60 0.2/0.4/0.6 s, 30-0 dB, 12 trials a cell): at
    ``run_weight`` 0.2 claps at RT60 0.4 s 1.01 -> 0.84 degrees on average, at 0.2 and 0.6 s -2%; noise bursts
    and speech within 1% (median cell); mean over all 72 cells 1.54 -> 1.52. 0.05 gained a little more on
    claps but put one speech trial at RT60 0.6 s, 0 dB far off (cell 4.7 -> 7.5). ``run_weight`` 1: no change.
    """
    if run_weight >= 1.0 or weights.shape[0] < 2:
        return weights
    on = weights > 0
    run = on[1:] & on[:-1]
    weights[1:][run] *= weights.dtype.type(run_weight)  # boolean indexing: faster than np.where on sparse onsets
    return weights
