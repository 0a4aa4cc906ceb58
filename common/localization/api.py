"""The public entry point :func:`localize`: validate, dispatch to one estimator family, check the result."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .ambiguity import apply_mirrors, resolve_front_back
from .centroid import centroid
from .checks import finish
from .estimate import Estimate, failed
from .gp import gp_basic
from .gp_fast import gp_fast
from .grid import grid_based
from .inputs import observations
from .ml import ml
from .model import FloatArray, Problem
from .rwls import rwls
from .wls import wls

Method = Literal["centroid", "wls", "rwls", "grid", "gp", "gp-fast", "ml"]
METHODS: tuple[str, ...] = get_args(Method)


@dataclass(frozen=True)
class Options:
    """Estimator parameters (appendix A.4 names where the thesis has them).

    range_m : side of the search grid centred on the WLS-DOA solution (``range``), metres; ML stays in the
        same box around its start.
    precision_m : grid spacing (``precision_grid``), metres; None picks the method's default.
    max_subset_size : largest RWLS-DOA subset; None means all sizes, as section 3.4 defines it.
    """

    range_m: float = 10.0
    precision_m: float | None = None
    max_subset_size: int | None = None


Solver = Callable[[Problem, Options], tuple[FloatArray, NDArray[np.bool_]]]


# Default ``precision_m`` per grid method: appendix A.4's common values.
DEFAULT_PRECISION_M = {"gp": 1e-2, "gp-fast": 1e-4, "grid": 1e-3}


def _converged(solver: Callable[[Problem], tuple[FloatArray, NDArray[np.bool_]]]) -> Solver:
    return lambda p, o: (solver(p)[0], np.ones(len(p.sensors_m), dtype=bool))


def _gridded(solver: Callable[[Problem, float, float], tuple[FloatArray, NDArray[np.bool_]]], name: str) -> Solver:
    def run(p: Problem, o: Options) -> tuple[FloatArray, NDArray[np.bool_]]:
        prec = DEFAULT_PRECISION_M[name] if o.precision_m is None else o.precision_m
        if not (prec > 0 and o.range_m > 0):
            raise ValueError(f"range_m and precision_m must be > 0, got {o.range_m} and {prec}")
        return solver(p, o.range_m, prec)[0], np.ones(len(p.sensors_m), dtype=bool)
    return run


SOLVERS: dict[str, Solver] = {
    "centroid": _converged(centroid),
    "wls": _converged(wls),
    "rwls": lambda p, o: (rwls(p, o.max_subset_size)[0], np.ones(len(p.sensors_m), dtype=bool)),
    "grid": _gridded(grid_based, "grid"),
    "gp": _gridded(gp_basic, "gp"),
    "gp-fast": _gridded(gp_fast, "gp-fast"),
    "ml": lambda p, o: ml(p, o.range_m),
}


def localize(
    positions_m: ArrayLike,
    azimuth_rad: ArrayLike,
    sigma_rad: ArrayLike,
    *,
    elevation_rad: ArrayLike | None = None,
    elevation_sigma_rad: ArrayLike | None = None,
    method: Method = "ml",
    position_sigma_m: ArrayLike | None = None,
    range_m: float = 10.0,
    precision_m: float | None = None,
    max_subset_size: int | None = None,
    front_back: ArrayLike | None = None,
    sensor_yaw_rad: ArrayLike | None = None,
    max_range_m: float = 1000.0,
) -> Estimate:
    """Locate one source from the world-frame bearings of N sensors.

    Parameters
    ----------
    positions_m : array_like, shape (N, 2) or (N, 3)
        World-frame sensor positions, metres.
    azimuth_rad : array_like, shape (N,)
        World-frame azimuth of the source seen from each sensor (sensor yaw already added), radians.
    sigma_rad : float or array_like, shape (N,)
        Standard deviation of each azimuth (eq. 4.1), radians; also of each elevation unless
        ``elevation_sigma_rad`` is given.
    elevation_rad : array_like, shape (N,), optional
        World-frame elevation above the x-y plane; required with (N, 3) positions, forbidden with (N, 2).
    elevation_sigma_rad : float or array_like, shape (N,), optional
        Standard deviation of each elevation, radians.
    method : {"ml", "wls", "centroid", "rwls", "grid", "gp", "gp-fast"}
        Estimator; "ml" (default) maximises the likelihood of the Gaussian angular model.
    position_sigma_m : float or array_like, shape (N,), optional
        Per-axis standard deviation of each sensor position, metres; inflates the angular variance to
        sigma^2 + (position_sigma_m / range)^2 in the likelihood-based methods.
    range_m, precision_m, max_subset_size
        See :class:`Options`.
    front_back : bool or array_like of bool, shape (N,), optional
        True for sensors (linear arrays) whose bearing may be the front-back mirror; the jointly most likely
        choice of hypotheses is kept and reported in ``Estimate.mirrored``.
    sensor_yaw_rad : float or array_like, shape (N,), optional
        World-frame yaw of each sensor frame; required when any ``front_back`` is True (the mirror of world
        bearing b is 2 yaw + pi - b).
    max_range_m : float
        Positions farther than this from the sensor centroid are reported as NaN with ``ok=False``.

    Returns
    -------
    Estimate
        Position, Cramér–Rao covariance, ``ok``/``reason`` and residual statistics.

    Raises
    ------
    ValueError
        If an argument has the wrong shape, a sigma is not positive, or ``method`` is unknown.
    """
    if method not in SOLVERS:
        raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}")
    obs = observations(positions_m, azimuth_rad, sigma_rad, elevation_rad=elevation_rad,
                       elevation_sigma_rad=elevation_sigma_rad, position_sigma_m=position_sigma_m)
    if obs.n < 2:
        return failed(obs.dims, obs.n, method, f"need bearings from at least 2 sensors, got {obs.n}")
    bad = obs.nonfinite_reason()
    if bad:
        return failed(obs.dims, obs.n, method, bad)
    problem = obs.problem()
    mirrored = None
    if front_back is not None:
        ambiguous, yaw = _ambiguity(front_back, sensor_yaw_rad, obs.n)
        mirrored = resolve_front_back(problem, ambiguous, yaw)
        problem = apply_mirrors(problem, mirrored, yaw)
    r, converged = SOLVERS[method](problem, Options(range_m, precision_m, max_subset_size))
    est = finish(problem, r[0], method, max_range_m=max_range_m, converged=bool(converged[0]))
    return est if mirrored is None else replace(est, mirrored=mirrored)


def _ambiguity(front_back: ArrayLike, sensor_yaw_rad: ArrayLike | None, n: int) -> tuple[
        NDArray[np.bool_], FloatArray]:
    flags = np.asarray(front_back, dtype=bool)
    flags = np.full(n, bool(flags)) if flags.ndim == 0 else flags
    if flags.shape != (n,):
        raise ValueError(f"front_back must be a bool or have shape ({n},), got shape {flags.shape}")
    if sensor_yaw_rad is None:
        if flags.any():
            raise ValueError("sensor_yaw_rad is required when any front_back is True (to mirror bearings)")
        return flags, np.zeros(n)
    yaw = np.asarray(sensor_yaw_rad, dtype=np.float64)
    yaw = np.full(n, float(yaw)) if yaw.ndim == 0 else yaw
    if yaw.shape != (n,) or not np.all(np.isfinite(yaw)):
        raise ValueError(f"sensor_yaw_rad must be a finite scalar or have shape ({n},), got {yaw.shape}")
    return flags, yaw
