"""Sound-event detection by signal power with hysteresis (the thesis' ``audio_signal_power_threshold``).

The thesis (appendix A.4) selects sources "with a minimum signal power", threshold 25-40 in HARK's units.
doanet measures power in dB relative to digital full scale (dBFS: a full-scale sine is -3 dB, the mean square
of samples in [-1, 1]) over the analysis band, per STFT frame. A frame opens an event when its power reaches
``threshold_db``; the event stays open until the power falls below ``threshold_db - hysteresis_db``, so a
sound hovering at the threshold does not flicker. Pure numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
BoolArray = NDArray[np.bool_]


def frame_power_db(power: FloatArray, nfft: int) -> FloatArray:
    """Band power of every frame in dBFS, shape (n_frames,).

    ``power`` (n_frames, n_bins) is the mic-averaged ``|X|^2`` of a Hann-windowed STFT
    (:func:`common.doa.weighting.bin_power`) over the band's one-sided bins; by Parseval the mean square of the
    band-passed signal is ``2 sum_f |X|^2 / (nfft * sum(w^2))`` with ``sum(w^2) = 3 nfft / 8`` for Hann.
    """
    mean_square = 2.0 * power.sum(axis=1) / (nfft * 0.375 * nfft)
    return np.asarray(10.0 * np.log10(np.maximum(mean_square, 1e-30)))


def detect_events(
    power_db: FloatArray, threshold_db: float, hysteresis_db: float, active: bool = False
) -> tuple[BoolArray, bool]:
    """Hysteresis gate over frame powers.

    Parameters
    ----------
    power_db : ndarray, shape (n_frames,)
        Frame power in dB (:func:`frame_power_db`).
    threshold_db : float
        Power at or above which an event opens.
    hysteresis_db : float
        An open event closes when power drops below ``threshold_db - hysteresis_db``; ``>= 0``.
    active : bool
        Whether an event was open at the end of the previous block.

    Returns
    -------
    mask : ndarray of bool, shape (n_frames,)
        True for frames inside an event.
    active_end : bool
        Whether an event is open after the last frame (pass it with the next block).
    """
    if hysteresis_db < 0 or not np.isfinite(threshold_db):
        raise ValueError(f"need a finite threshold and hysteresis_db >= 0, got {threshold_db}, {hysteresis_db}")
    p = np.asarray(power_db, dtype=float)
    # Inside the hysteresis band a frame keeps the previous state, so the state at t is that of the last
    # frame at or before t outside the band (or the carried-in state): a forward fill, without a Python loop.
    above = p >= threshold_db
    decisive = above | (p < threshold_db - hysteresis_db)
    last = np.maximum.accumulate(np.where(decisive, np.arange(p.size), -1)) if p.size else np.zeros(0, int)
    mask = np.where(last >= 0, above[last], bool(active))  # above[-1] where last < 0 is never used
    return mask, bool(mask[-1]) if mask.size else bool(active)
