"""The result type every estimator returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _frozen(a: NDArray[np.generic]) -> NDArray[np.generic]:
    a = np.array(a, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Estimate:
    """One source position estimate.

    Attributes
    ----------
    position_m : ndarray, shape (d,)
        World-frame position, d = 2 or 3. Finite whenever a position could be computed (also for some
        ``ok=False`` results, as a best effort within ``max_range_m``); all NaN otherwise.
    covariance_m2 : ndarray, shape (d, d)
        Cramér–Rao covariance of the Gaussian angular model at ``position_m`` (inverse Fisher
        information); NaN when the position is NaN or the information matrix is singular.
    ok : bool
        True when the estimate is usable.
    reason : str
        Why ``ok`` is False; "" when ok.
    method : str
        Estimator name ("ml", "wls", ...).
    residual_rms_rad : float
        RMS of the wrapped angular residuals (azimuth, and elevation in 3-D) at ``position_m``.
    n_sensors : int
        Number of sensors (bearings) used.
    chi2 : float
        Sum of squared residuals normalised by the (effective) sigmas.
    mirrored : ndarray of bool, shape (n_sensors,), or None
        For ``front_back`` sensors, True where the mirror bearing was kept; None if no sensor was ambiguous.
    """

    position_m: FloatArray
    covariance_m2: FloatArray
    ok: bool
    reason: str
    method: str
    residual_rms_rad: float
    n_sensors: int
    chi2: float = float("nan")
    mirrored: NDArray[np.bool_] | None = field(default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _frozen(self.position_m))
        object.__setattr__(self, "covariance_m2", _frozen(self.covariance_m2))
        if self.mirrored is not None:
            object.__setattr__(self, "mirrored", _frozen(self.mirrored))

    @property
    def dims(self) -> int:
        """Number of spatial dimensions (2 or 3)."""
        return int(self.position_m.shape[0])


def failed(dims: int, n_sensors: int, method: str, reason: str) -> Estimate:
    """An ``ok=False`` estimate with NaN position and covariance."""
    return Estimate(
        position_m=np.full(dims, np.nan),
        covariance_m2=np.full((dims, dims), np.nan),
        ok=False,
        reason=reason,
        method=method,
        residual_rms_rad=float("nan"),
        n_sensors=n_sensors,
    )
