"""A source beside a sensor (issue 11): localized, not refused, in 2-D and 3-D; degenerate input still refused."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.localization import localize, localize_batch

from .conftest import true_bearings

SIGMA5 = float(np.radians(5.0))
SENSORS_2D = np.array([[1.0, 1.0], [9.0, 2.0], [6.0, 9.0]])
SENSORS_3D = np.array([[1.0, 1.0, 1.0], [9.0, 2.0, 2.5], [6.0, 9.0, 0.5], [2.0, 8.0, 2.0]])


@pytest.mark.parametrize("dist_m", [0.05, 0.1, 0.3, 1.0])
def test_noise_free_source_beside_a_sensor_is_exact(dist_m: float) -> None:
    source = SENSORS_2D[0] + dist_m * np.array([np.cos(2.0), np.sin(2.0)])
    az, _ = true_bearings(SENSORS_2D, source)
    est = localize(SENSORS_2D, az, SIGMA5)
    assert est.ok, est.reason
    np.testing.assert_allclose(est.position_m, source, atol=1e-4)


def _trials(rng: np.random.Generator, n: int, dist_m: float, dims: int, trials: int) -> tuple[int, float]:
    refused, errors = 0, []
    for _ in range(trials):
        sensors = rng.uniform(0.0, 10.0, (n, dims))
        u = rng.standard_normal(dims)
        source = sensors[0] + dist_m * u / np.linalg.norm(u)
        az, el = true_bearings(sensors, source)
        az = az + rng.normal(0.0, SIGMA5, n)
        el = None if el is None else el + rng.normal(0.0, SIGMA5, n)
        est = localize(sensors, az, SIGMA5, elevation_rad=el)
        refused += not est.ok
        errors.append(float(np.linalg.norm(est.position_m - source)))
    return refused, float(np.mean(errors))


@pytest.mark.parametrize(("n", "dims"), [(3, 2), (5, 2), (3, 3)])
def test_sources_beside_a_sensor_are_localized(rng: np.random.Generator, n: int, dims: int) -> None:
    # Before the fix 35% / 26% / 6% of these were refused with 3 sensors ("collapsed onto sensor").
    for dist in (0.1, 0.3, 1.0):
        refused, mean = _trials(rng, n, dist, dims, 40)
        assert refused <= 1, (dist, refused)
        assert mean < 0.6, (dist, mean)


def test_estimate_on_the_sensor_is_ok_and_matches_the_batch_path() -> None:
    # The others cross slightly behind sensor 0, which says the source is in front: the ML supremum is on it.
    sensors = np.array([[0.0, 0.0], [5.0, 5.0], [5.0, -5.0], [6.0, 0.5]])
    az, _ = true_bearings(sensors, np.array([0.3, 0.0]))
    az += np.array([0.0, -0.05, 0.05, 0.0])
    single = localize(sensors, az, 0.05)
    batch = localize_batch(sensors[None], az[None], 0.05)
    assert single.ok and bool(batch.ok[0])
    np.testing.assert_allclose(single.position_m, sensors[0])
    np.testing.assert_allclose(batch.position_m[0], sensors[0])
    np.testing.assert_allclose(batch.covariance_m2[0], single.covariance_m2)


def test_source_behind_a_linear_array_beside_it_is_localized() -> None:
    # Sensor 0 is a linear array facing +x (yaw 0); the source is 0.3 m behind it, so it reports the mirror.
    sensors = np.array([[2.0, 2.0], [9.0, 2.0], [6.0, 9.0], [1.0, 8.0]])
    source = sensors[0] + 0.3 * np.array([np.cos(2.6), np.sin(2.6)])
    az, _ = true_bearings(sensors, source)
    az[0] = np.pi - az[0]
    est = localize(sensors, az, SIGMA5, front_back=[True, False, False, False], sensor_yaw_rad=np.zeros(4))
    assert est.ok, est.reason
    assert est.mirrored is not None and bool(est.mirrored[0])
    assert np.linalg.norm(est.position_m - source) < 0.05


def test_source_on_the_line_of_collinear_sensors_is_still_refused() -> None:
    sensors = np.array([[0.0, 0.0], [3.0, 0.0], [7.0, 0.0]])
    az, _ = true_bearings(sensors, np.array([10.0, 0.0]))
    est = localize(sensors, az, SIGMA5)
    assert not est.ok and est.reason


def test_a_vague_but_determined_estimate_is_given_with_its_covariance() -> None:
    # Sensors 1 and 2 are 0.37 m apart and 4 m from the source beside sensor 0: their bearings nearly agree, so
    # the range along them is poorly known (1-sigma beyond the mean sensor range) but the bearings fit a point.
    sensors = np.array([[3.83, 6.92], [7.06, 4.34], [7.32, 4.61]])
    az = np.radians([145.7, 142.7, 147.4])
    est = localize(sensors, az, SIGMA5)
    assert est.ok, est.reason
    worst_sd = float(np.sqrt(np.linalg.eigvalsh(est.covariance_m2)[-1]))
    assert worst_sd > np.linalg.norm(sensors - est.position_m, axis=1).mean()
    batch = localize_batch(sensors[None], az[None], SIGMA5)
    assert bool(batch.ok[0])
    np.testing.assert_allclose(batch.position_m[0], est.position_m, atol=1e-3)


@pytest.mark.parametrize("dims", [2, 3])
@pytest.mark.parametrize("position_sigma", [None, 0.05])
def test_the_pruned_sensor_position_search_is_exact(rng: np.random.Generator, dims: int,
                                                    position_sigma: float | None) -> None:
    """``sensors_fitting_better`` (lower bound from a few sensors, then full sums) picks exactly the sensors
    whose position fits better than the given cost, as the O(N^2) ``at_sensors`` does."""
    from doanet.common.localization.boundary import at_sensors, sensors_fitting_better
    from doanet.common.localization.model import Problem

    b, n = 300, 8
    sensors = rng.uniform(0.0, 10.0, (b, n, dims))
    # Sources beside sensor 0 in half the rows, anywhere in the others: both branches of the bound occur.
    source = np.where(np.arange(b)[:, None] % 2 == 0, sensors[:, 0] + rng.normal(0.0, 0.2, (b, dims)),
                      rng.uniform(0.0, 10.0, (b, dims)))
    off = source[:, None, :] - sensors
    meas = np.arctan2(off[..., 1], off[..., 0])
    if dims == 3:
        meas = np.concatenate([meas, np.arctan2(off[..., 2], np.hypot(off[..., 0], off[..., 1]))], axis=1)
    meas = meas + rng.normal(0.0, SIGMA5, meas.shape)
    ps = None if position_sigma is None else np.full((b, n), position_sigma)
    problem = Problem(sensors, meas, np.full(meas.shape, SIGMA5), ps)
    cost = rng.uniform(0.0, 3.0 * meas.shape[1], b)
    expected = at_sensors(problem) < cost[:, None]
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(sensors_fitting_better(problem, cost), expected)


def test_source_beside_a_sensor_outside_the_search_box_is_found() -> None:
    # Three sensors nearly on a line: WLS-DOA, the centre of ML's 10 m box, lands 8 m from the source, which
    # is 0.3 m from sensor 0 (localization_near, seed 7). Inside the box every fit is behind sensor 0 and
    # inconsistent, so the search follows sensor 0's ray beyond the box, where the likelihood's supremum is.
    sensors = np.array([[1.42, 2.8653], [9.4792, 2.5612], [5.3589, 1.2776]])
    az = np.array([-0.10934, 3.01846, 2.91151])
    est = localize(sensors, az, SIGMA5)
    assert est.ok, est.reason
    np.testing.assert_allclose(est.position_m, sensors[0], atol=1e-9)
