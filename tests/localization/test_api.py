"""localize(): exactness, validation and degenerate geometry."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.localization import METHODS, localize

from .conftest import true_bearings

SENSORS_2D = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [5.0, -2.0]])
SOURCE_2D = np.array([3.3, 6.1])
SENSORS_3D = np.array([[0.0, 0.0, 0.5], [10.0, 0.0, 2.0], [10.0, 10.0, 1.0], [0.0, 10.0, 3.0], [5, -2, 0]])
SOURCE_3D = np.array([3.3, 6.1, 1.7])


@pytest.mark.parametrize("method", METHODS)
def test_noise_free_2d_is_exact(method: str) -> None:
    az, _ = true_bearings(SENSORS_2D, SOURCE_2D)
    est = localize(SENSORS_2D, az, 0.05, method=method)  # type: ignore[arg-type]
    assert est.ok, est.reason
    tol = {"grid": 2e-3, "gp": 2e-2, "gp-fast": 2e-4}.get(method, 1e-6)
    np.testing.assert_allclose(est.position_m, SOURCE_2D, atol=tol)
    assert est.method == method and est.n_sensors == 5


@pytest.mark.parametrize("method", METHODS)
def test_noise_free_3d_is_exact(method: str) -> None:
    az, el = true_bearings(SENSORS_3D, SOURCE_3D)
    kw = {"precision_m": 0.05, "range_m": 2.0} if method == "gp" else {}
    est = localize(SENSORS_3D, az, 0.05, elevation_rad=el, method=method, **kw)  # type: ignore[arg-type]
    assert est.ok, est.reason
    tol = {"grid": 2e-3, "gp": 5e-2, "gp-fast": 5e-3}.get(method, 1e-6)
    np.testing.assert_allclose(est.position_m, SOURCE_3D, atol=tol)
    assert est.covariance_m2.shape == (3, 3)


def test_estimate_is_frozen() -> None:
    az, _ = true_bearings(SENSORS_2D, SOURCE_2D)
    est = localize(SENSORS_2D, az, 0.05)
    with pytest.raises(ValueError):
        est.position_m[0] = 1.0
    with pytest.raises(AttributeError):
        est.ok = False  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"positions_m": np.zeros((3, 4))}, r"shape \(N, 2\) or \(N, 3\)"),
        ({"azimuth_rad": np.zeros(4)}, r"azimuth_rad must have shape \(5,\)"),
        ({"sigma_rad": np.ones(3)}, r"sigma_rad must be a scalar or have shape \(5,\)"),
        ({"sigma_rad": 0.0}, r"sigma_rad must be > 0"),
        ({"position_sigma_m": -1.0}, r"position_sigma_m must be >= 0"),
        ({"elevation_rad": np.zeros(5)}, r"positions_m has shape \(N, 2\)"),
        ({"method": "magic"}, r"method must be one of"),
    ],
)
def test_invalid_arguments_raise_value_error(kwargs: dict[str, object], match: str) -> None:
    az, _ = true_bearings(SENSORS_2D, SOURCE_2D)
    args: dict[str, object] = {"positions_m": SENSORS_2D, "azimuth_rad": az, "sigma_rad": 0.05} | kwargs
    with pytest.raises(ValueError, match=match):
        localize(**args)  # type: ignore[arg-type]


def test_3d_positions_without_elevation_raise() -> None:
    with pytest.raises(ValueError, match="need elevation_rad"):
        localize(SENSORS_3D, np.zeros(5), 0.1)


@pytest.mark.parametrize("method", METHODS)
def test_single_sensor_is_flagged(method: str) -> None:
    est = localize([[0.0, 0.0]], [0.3], 0.1, method=method)  # type: ignore[arg-type]
    assert not est.ok and "at least 2" in est.reason
    assert np.all(np.isnan(est.position_m))


@pytest.mark.parametrize("method", METHODS)
def test_nan_input_is_flagged(method: str) -> None:
    az, _ = true_bearings(SENSORS_2D, SOURCE_2D)
    az[2] = np.nan
    est = localize(SENSORS_2D, az, 0.05, method=method)  # type: ignore[arg-type]
    assert not est.ok and "azimuth_rad" in est.reason


@pytest.mark.parametrize("method", METHODS)
def test_parallel_bearings_are_flagged(method: str) -> None:
    sensors = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]])
    est = localize(sensors, np.zeros(3), 0.05, method=method)  # type: ignore[arg-type]
    assert not est.ok and est.reason
    assert not np.all(np.isfinite(est.position_m)) or np.linalg.norm(est.position_m) < 1000.0


@pytest.mark.parametrize("method", ["wls", "ml"])
def test_near_parallel_far_intersection_is_not_reported_as_ok(method: str) -> None:
    # Lines meet about 57 km away: not a usable fix for a 1 m baseline.
    sensors = np.array([[0.0, 0.0], [0.0, 1.0]])
    est = localize(sensors, [1e-5, -1e-5 + 0.0], 0.05, method=method)  # type: ignore[arg-type]
    assert not est.ok
    assert not np.all(np.isfinite(est.position_m)) or np.linalg.norm(est.position_m) <= 1000.0


@pytest.mark.parametrize("method", ["wls", "ml"])
def test_source_behind_sensors_is_flagged(method: str) -> None:
    # The two rays diverge: the lines cross at (-1, 0.5), behind both sensors.
    sensors = np.array([[0.0, 0.0], [0.0, 1.0]])
    az = np.array([np.arctan2(-0.5, 1.0), np.arctan2(0.5, 1.0)])
    est = localize(sensors, az, 0.05, method=method)  # type: ignore[arg-type]
    assert not est.ok
    assert "behind" in est.reason or "constrained" in est.reason or "no solution" in est.reason


def test_source_beside_a_sensor_that_the_others_place_behind_it_is_put_on_the_sensor() -> None:
    # B, C, D intersect just behind A, while A says the source is in front of it. Along A's own ray A's
    # residual is zero and the others' likelihood grows all the way to A: the supremum, and the ML answer,
    # is A itself (the source is 0.3 m away), with the others' uncertainty along A's ray as covariance.
    sensors = np.array([[0.0, 0.0], [5.0, 5.0], [5.0, -5.0], [6.0, 0.5]])
    source = np.array([0.3, 0.0])
    az, _ = true_bearings(sensors, source)
    az += np.array([0.0, -0.05, 0.05, 0.0])
    est = localize(sensors, az, 0.05, method="ml")
    assert est.ok, est.reason
    np.testing.assert_allclose(est.position_m, sensors[0])
    along = np.sqrt(est.covariance_m2[0, 0])
    assert 0.1 < along < 1.0 and np.sqrt(est.covariance_m2[1, 1]) < 0.1
    # WLS-DOA has no such treatment: its lines cross behind A, and it says so.
    wls = localize(sensors, az, 0.05, method="wls")
    assert not wls.ok and "behind" in wls.reason
