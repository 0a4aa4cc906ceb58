"""Validation of the public inputs: shapes are checked here, once, with messages that say what is expected."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .model import FloatArray, Problem


@dataclass(frozen=True)
class Observations:
    """Validated single-problem inputs (N sensors, d = 2 or 3 dimensions)."""

    positions_m: FloatArray  # (N, d)
    azimuth_rad: FloatArray  # (N,)
    sigma_rad: FloatArray  # (N,)
    elevation_rad: FloatArray | None = None  # (N,)
    elevation_sigma_rad: FloatArray | None = None  # (N,)
    position_sigma_m: FloatArray | None = None  # (N,)

    @property
    def n(self) -> int:
        return int(self.positions_m.shape[0])

    @property
    def dims(self) -> int:
        return int(self.positions_m.shape[1])

    def problem(self) -> Problem:
        """The batch-of-one :class:`Problem` of these observations."""
        if self.elevation_rad is None:
            meas, sig = self.azimuth_rad, self.sigma_rad
        else:
            esig = self.sigma_rad if self.elevation_sigma_rad is None else self.elevation_sigma_rad
            meas = np.concatenate([self.azimuth_rad, self.elevation_rad])
            sig = np.concatenate([self.sigma_rad, esig])
        ps = None if self.position_sigma_m is None else self.position_sigma_m[None, :]
        return Problem(self.positions_m[None], meas[None], sig[None], ps)

    def nonfinite_reason(self) -> str:
        """'' if every value is finite, else which input holds NaN or inf."""
        for name in ("positions_m", "azimuth_rad", "sigma_rad", "elevation_rad", "elevation_sigma_rad",
                     "position_sigma_m"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(value)):
                return f"non-finite value in {name}"
        return ""


def per_sensor(value: ArrayLike, n: int, name: str, *, positive: bool) -> FloatArray:
    """Broadcast a scalar or (n,) input to (n,) floats, or raise ValueError naming the input."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got min {np.nanmin(arr)}")
    if not positive and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0, got min {np.nanmin(arr)}")
    return arr


def observations(
    positions_m: ArrayLike,
    azimuth_rad: ArrayLike,
    sigma_rad: ArrayLike,
    *,
    elevation_rad: ArrayLike | None = None,
    elevation_sigma_rad: ArrayLike | None = None,
    position_sigma_m: ArrayLike | None = None,
) -> Observations:
    """Check shapes and signs; see :func:`common.localization.localize` for the meaning of each input."""
    pos = np.asarray(positions_m, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError(f"positions_m must have shape (N, 2) or (N, 3), got shape {pos.shape}")
    n, d = pos.shape
    az = np.asarray(azimuth_rad, dtype=np.float64)
    if az.shape != (n,):
        raise ValueError(f"azimuth_rad must have shape ({n},) to match positions_m, got shape {az.shape}")
    if d == 3 and elevation_rad is None:
        raise ValueError("positions_m of shape (N, 3) need elevation_rad; pass positions_m[:, :2] for 2-D")
    if d == 2 and elevation_rad is not None:
        raise ValueError("elevation_rad was given but positions_m has shape (N, 2); pass (N, 3) positions")
    el = None
    if elevation_rad is not None:
        el = np.asarray(elevation_rad, dtype=np.float64)
        if el.shape != (n,):
            raise ValueError(f"elevation_rad must have shape ({n},), got shape {el.shape}")
    esig = None if elevation_sigma_rad is None else per_sensor(
        elevation_sigma_rad, n, "elevation_sigma_rad", positive=True)
    psig = None if position_sigma_m is None else per_sensor(
        position_sigma_m, n, "position_sigma_m", positive=False)
    sig = per_sensor(sigma_rad, n, "sigma_rad", positive=True)
    return Observations(pos, az, sig, el, esig, psig)
