"""Shared helpers for the DOA core tests: exact synthetic plane waves."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from doanet.common.doa.arrays import SPEED_OF_SOUND_M_S, MicArray
from doanet.common.geometry import direction_from_angles as unit_vectors

FS_HZ = 16000


def plane_wave(
    array: MicArray, azimuth_rad: float, elevation_rad: float = 0.0, n: int = 8000, seed: int = 0
) -> NDArray[np.float64]:
    """White noise arriving as a far-field plane wave, (n_mics, n), exact fractional delays via the FFT."""
    rng = np.random.default_rng(seed)
    m = n + 2048
    spectrum = np.fft.rfft(rng.normal(size=m))
    freqs = np.fft.rfftfreq(m, 1.0 / FS_HZ)
    u = unit_vectors(np.array(azimuth_rad), np.array(elevation_rad))
    advance_s = array.positions_m @ u / SPEED_OF_SOUND_M_S
    x = np.array([np.fft.irfft(spectrum * np.exp(2j * np.pi * freqs * a), m) for a in advance_s])
    return 0.1 * x[:, 1024 : 1024 + n]


def angle_between_deg(az1: float, el1: float, az2: float, el2: float) -> float:
    """Great-circle angle between two directions, degrees."""
    c = float(unit_vectors(np.array(az1), np.array(el1)) @ unit_vectors(np.array(az2), np.array(el2)))
    return float(np.rad2deg(np.arccos(np.clip(c, -1.0, 1.0))))
