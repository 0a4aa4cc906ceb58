"""Spatial covariance matrices of STFT bins, optionally weighted per time-frequency bin. Pure numpy."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
ComplexArray = NDArray[np.complexfloating[Any, Any]]


def spatial_covariance(spec: ComplexArray, weights: FloatArray | None = None) -> ComplexArray:
    """Weighted spatial covariance per frequency bin.

    Parameters
    ----------
    spec : ndarray, shape (n_mics, n_frames, n_bins), complex
        STFT of the analysed block, restricted to the band.
    weights : ndarray, shape (n_frames, n_bins), optional
        Non-negative weight of every time-frequency bin (default: all ones).

    Returns
    -------
    ndarray, shape (n_bins, n_mics, n_mics), complex Hermitian
        ``R[f] = sum_t w[t, f] x[:, t, f] x[:, t, f]^H / sum_t w[t, f]`` (zero where all weights are zero).
    """
    if spec.ndim != 3:
        raise ValueError(f"spec must have shape (n_mics, n_frames, n_bins), got {spec.shape}")
    xf = np.transpose(spec, (2, 0, 1))  # (F, M, T)
    if weights is None:
        return np.asarray(xf @ xf.conj().transpose(0, 2, 1) / spec.shape[1])
    w = np.asarray(weights, dtype=float).T  # (F, T)
    if w.shape != (spec.shape[2], spec.shape[1]):
        raise ValueError(f"weights must have shape (n_frames, n_bins)={spec.shape[1:]}, got {weights.shape}")
    norm = w.sum(axis=1)
    cov = (xf * w[:, None, :]) @ xf.conj().transpose(0, 2, 1)
    return np.asarray(cov / np.where(norm > 0, norm, 1.0)[:, None, None])


def phat_normalise(spec: ComplexArray, floor: float = 1e-12) -> ComplexArray:
    """Unit-modulus STFT (phase transform): every coefficient divided by its magnitude."""
    return np.asarray(spec / np.maximum(np.abs(spec), floor))
