"""Broadband MUSIC with per-bin normalisation (NormMUSIC), vectorised over bins and grid. Pure numpy."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
ComplexArray = NDArray[np.complexfloating[Any, Any]]
MUSIC_REGULARISATION = 1e-3


def noise_subspace(cov: ComplexArray, n_sources: int) -> ComplexArray:
    """Eigenvectors of the ``n_mics - n_sources`` smallest eigenvalues, shape (n_bins, n_mics, n_noise)."""
    n_mics = cov.shape[-1]
    if not 1 <= n_sources < n_mics:
        raise ValueError(f"MUSIC needs 1 <= n_sources < n_mics={n_mics}, got {n_sources}")
    _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues
    return np.asarray(vecs[:, :, : n_mics - n_sources])


def narrowband_music(noise_vecs: ComplexArray, steer: ComplexArray) -> FloatArray:
    """Narrowband MUSIC pseudo-spectra ``|a|^2 / (|E_n^H a|^2 + eps |a|^2)``, shape (n_bins, n_dirs).

    ``eps`` (:data:`MUSIC_REGULARISATION`) bounds the pseudo-spectrum at ``1 / eps`` for noise-free data, so
    that no single bin or coherent group can swamp the broadband sum; it does not move any peak.

    ``noise_vecs`` (n_bins, n_mics, n_noise) from :func:`noise_subspace`; ``steer`` (n_bins, n_dirs, n_mics)
    unit-modulus steering vectors (:func:`common.doa.grid.steering`).
    """
    proj = np.sum(np.abs(steer.conj() @ noise_vecs) ** 2, axis=-1)
    return np.asarray(1.0 / (proj / steer.shape[-1] + MUSIC_REGULARISATION))


def music_spectrum(
    cov: ComplexArray,
    steer: ComplexArray,
    n_sources: int = 1,
    normalise: bool = True,
    bin_weights: FloatArray | None = None,
) -> FloatArray:
    """Broadband MUSIC pseudo-spectrum, shape (n_dirs,).

    Parameters
    ----------
    cov : ndarray, shape (n_bins, n_mics, n_mics)
        Spatial covariance per bin.
    steer : ndarray, shape (n_bins, n_dirs, n_mics)
        Unit-modulus steering vectors.
    n_sources : int
        Signal-subspace dimension.
    normalise : bool
        Divide each bin's narrowband spectrum by its maximum over ``steer``'s directions before summing, so
        every bin votes equally whatever its power (NormMUSIC); otherwise loud bins dominate.
    bin_weights : ndarray, shape (n_bins,), optional
        Weight of every bin in the sum (default: equal).

    Returns
    -------
    ndarray, shape (n_dirs,)
        ``sum_f w_f P_f(u) / max_u P_f(u)`` (or without the division); with ``normalise`` it lies in
        ``[0, sum_f w_f]``.
    """
    narrow = narrowband_music(noise_subspace(cov, n_sources), steer)
    if normalise:
        narrow = narrow / narrow.max(axis=1, keepdims=True)
    w = np.ones(cov.shape[0]) if bin_weights is None else np.asarray(bin_weights, float)
    return np.asarray(w @ narrow)
