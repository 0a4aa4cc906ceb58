"""Vectorised localization of many independent problems at once (ML-DOA and WLS-DOA)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .boundary import boundary_covariance, settle
from .ml import ml
from .model import FloatArray, Problem, sensors_behind
from .wls import wls


@dataclass(frozen=True)
class BatchEstimates:
    """Estimates of B problems: position_m (B, d), covariance_m2 (B, d, d), ok (B,), chi2 (B,)."""

    position_m: FloatArray
    covariance_m2: FloatArray
    ok: NDArray[np.bool_]
    chi2: FloatArray


def _broadcast(value: ArrayLike | None, shape: tuple[int, int], name: str) -> FloatArray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float64)
    try:
        return np.ascontiguousarray(np.broadcast_to(arr, shape))
    except ValueError:
        raise ValueError(f"{name} must broadcast to shape {shape}, got shape {arr.shape}") from None


def localize_batch(
    positions_m: ArrayLike,
    azimuth_rad: ArrayLike,
    sigma_rad: ArrayLike,
    *,
    elevation_rad: ArrayLike | None = None,
    position_sigma_m: ArrayLike | None = None,
    method: Literal["ml", "wls"] = "ml",
) -> BatchEstimates:
    """Locate one source in each of B problems with the same number N of sensors.

    Parameters
    ----------
    positions_m : array_like, shape (B, N, 2) or (B, N, 3)
    azimuth_rad : array_like, shape (B, N)
    sigma_rad : float or array_like broadcastable to (B, N)
    elevation_rad : array_like, shape (B, N), required in 3-D
    position_sigma_m : float or array_like broadcastable to (B, N), optional
    method : {"ml", "wls"}

    Returns
    -------
    BatchEstimates
        ``ok`` is False where no finite solution was found, the information is singular, or a residual
        exceeds 90 degrees; :func:`common.localization.localize` gives the reason for a single problem.
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[2] not in (2, 3):
        raise ValueError(f"positions_m must have shape (B, N, 2) or (B, N, 3), got {pos.shape}")
    if method not in ("ml", "wls"):
        raise ValueError(f"method must be 'ml' or 'wls', got {method!r}")
    shape = pos.shape[:2]
    az = _broadcast(azimuth_rad, shape, "azimuth_rad")
    sig = _broadcast(sigma_rad, shape, "sigma_rad")
    assert az is not None and sig is not None
    if (pos.shape[2] == 3) != (elevation_rad is not None):
        raise ValueError("elevation_rad is required with 3-D positions and forbidden with 2-D ones")
    meas = az
    if elevation_rad is not None:
        el = _broadcast(elevation_rad, shape, "elevation_rad")
        assert el is not None
        meas, sig = np.concatenate([az, el], axis=1), np.concatenate([sig, sig], axis=1)
    problem = Problem(pos, meas, sig, _broadcast(position_sigma_m, shape, "position_sigma_m"))
    r, good = ml(problem) if method == "ml" else wls(problem)
    if method == "wls":
        good = ~good
    finite: NDArray[np.bool_] = np.all(np.isfinite(r), axis=1)
    settled, k, lin = settle(problem, r)
    r = np.where(finite[:, None], settled, r)
    cov, _ = boundary_covariance(problem, k, lin)
    ok = good & finite & np.isfinite(cov[:, 0, 0]) & ~sensors_behind(problem, lin[0]).any(axis=1)
    return BatchEstimates(r, cov, ok, (lin[0] ** 2 * lin[1]).sum(axis=1))
