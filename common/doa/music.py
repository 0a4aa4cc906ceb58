"""Narrowband MUSIC pieces (noise subspace, pseudo-spectrum), vectorised over bins and grid. Pure numpy.

The broadband, per-bin normalised sum (NormMUSIC) is built from them in :mod:`.spectra`.
"""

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
