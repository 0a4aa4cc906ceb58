"""Estimator families: analytic cases, GP-DOA fast vs basic, and seeded statistics."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.localization import localize, localize_batch
from doanet.common.localization.gp import gp_basic
from doanet.common.localization.gp_fast import gp_fast
from doanet.common.localization.inputs import observations
from doanet.common.localization.model import crb_covariance

from .conftest import true_bearings


def _scenes(rng: np.random.Generator, n_trials: int, n_sensors: int, sigma: float, dims: int = 2) -> list[
        tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]]:
    out = []
    for _ in range(n_trials):
        sensors = rng.uniform(0.0, 10.0, (n_sensors, dims))
        source = rng.uniform(0.0, 10.0, dims)
        az, el = true_bearings(sensors, source)
        az = az + rng.normal(0.0, sigma, n_sensors)
        el = None if el is None else el + rng.normal(0.0, sigma, n_sensors)
        out.append((sensors, source, az, el))
    return out


def test_centroid_of_a_triangle_is_the_mean_of_its_vertices() -> None:
    # Three lines forming the triangle (0,0), (4,0), (0,3): the centroid is (4/3, 1).
    sensors = np.array([[-1.0, 0.0], [0.0, -1.0], [-1.0, 3.75]])
    az = np.array([0.0, np.pi / 2, np.arctan2(-0.75, 1.0)])  # y = 0; x = 0; line through (0, 3) and (4, 0)
    est = localize(sensors, az, 0.1, method="centroid")
    np.testing.assert_allclose(est.position_m, [4.0 / 3.0, 1.0], atol=1e-12)


def test_wls_minimises_weighted_squared_line_distances() -> None:
    # Two perpendicular lines x = 1 and y = 2 with a third, down-weighted line y = 4: eq. 3.10 gives
    # y = (w1 * 2 + w2 * 4) / (w1 + w2) with w = 1 / sigma^2.
    sensors = np.array([[1.0, -5.0], [-5.0, 2.0], [-5.0, 4.0]])
    az = np.array([np.pi / 2, 0.0, 0.0])
    sig = np.array([0.1, 0.1, 0.2])
    est = localize(sensors, az, sig, method="wls")
    np.testing.assert_allclose(est.position_m, [1.0, (100 * 2 + 25 * 4) / 125], atol=1e-12)


def test_rwls_drops_the_outlier_sensor() -> None:
    sensors = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [5.0, -3.0]])
    source = np.array([4.0, 6.0])
    az, _ = true_bearings(sensors, source)
    az[4] += 0.4
    rwls = localize(sensors, az, 0.05, method="rwls")
    wls = localize(sensors, az, 0.05, method="wls")
    assert np.linalg.norm(rwls.position_m - source) < 1e-9 < np.linalg.norm(wls.position_m - source)


@pytest.mark.parametrize("dims", [2, 3])
def test_gp_fast_equals_gp_basic_on_unimodal_cases(dims: int, rng: np.random.Generator) -> None:
    for sensors, _, az, el in _scenes(rng, 5, 6, 0.03, dims):
        problem = observations(sensors, az, 0.03, elevation_rad=el).problem()
        range_m, prec = (4.0, 0.02) if dims == 2 else (3.0, 0.05)
        basic, _ = gp_basic(problem, range_m, prec)
        fast, _ = gp_fast(problem, range_m, prec)
        np.testing.assert_allclose(fast, basic, atol=1e-9)


def test_gp_and_ml_agree_to_the_grid_precision(rng: np.random.Generator) -> None:
    for sensors, _, az, _ in _scenes(rng, 5, 8, np.deg2rad(5)):
        ml = localize(sensors, az, 0.087)
        fast = localize(sensors, az, 0.087, method="gp-fast", precision_m=1e-4)
        assert np.linalg.norm(ml.position_m - fast.position_m) < 2e-3


def _mean_error(method: str, scenes: list, sigma: float) -> float:  # type: ignore[type-arg]
    errs = [np.linalg.norm(localize(s, a, sigma, elevation_rad=e, method=method).position_m - r)  # type: ignore[arg-type]
            for s, r, a, e in scenes]
    return float(np.mean(errs))


def test_ml_reaches_the_cramer_rao_bound_2d(rng: np.random.Generator) -> None:
    # 300 seeded scenes, 10 sensors, 5 degrees: ML's RMSE within 10% of the averaged CRB's, WLS worse.
    sigma = np.deg2rad(5.0)
    scenes = _scenes(rng, 300, 10, sigma)
    sq_ml, sq_wls, bound = [], [], []
    for s, r, a, _ in scenes:
        sq_ml.append(np.sum((localize(s, a, sigma).position_m - r) ** 2))
        sq_wls.append(np.sum((localize(s, a, sigma, method="wls").position_m - r) ** 2))
        bound.append(np.trace(crb_covariance(observations(s, a, sigma).problem(), r[None])[0]))
    rmse_ml, rmse_wls, rmse_crb = (float(np.sqrt(np.mean(x))) for x in (sq_ml, sq_wls, bound))
    assert abs(rmse_ml / rmse_crb - 1.0) < 0.10
    assert rmse_wls > 1.2 * rmse_ml


def test_ml_3d_beats_wls_and_tracks_the_bound(rng: np.random.Generator) -> None:
    sigma = np.deg2rad(5.0)
    scenes = _scenes(rng, 150, 10, sigma, dims=3)
    ml, wls = _mean_error("ml", scenes, sigma), _mean_error("wls", scenes, sigma)
    assert ml < 0.9 * wls
    assert ml < 0.5  # a broken 3-D model lands metres away in a 10 m room


def test_position_sigma_lowers_ml_error_under_pose_noise(rng: np.random.Generator) -> None:
    sigma, pos_sigma = np.deg2rad(5.0), 0.5
    plain, aware = [], []
    for s, r, a, _ in _scenes(rng, 200, 10, sigma):
        noisy = s + rng.normal(0.0, pos_sigma, s.shape)
        plain.append(np.linalg.norm(localize(noisy, a, sigma).position_m - r))
        aware.append(np.linalg.norm(localize(noisy, a, sigma, position_sigma_m=pos_sigma).position_m - r))
    assert np.mean(aware) < 0.95 * np.mean(plain)


def test_batch_matches_single_estimates(rng: np.random.Generator) -> None:
    scenes = _scenes(rng, 20, 7, 0.05)
    pos = np.stack([s for s, _, _, _ in scenes])
    az = np.stack([a for _, _, a, _ in scenes])
    batch = localize_batch(pos, az, 0.05)
    single = np.stack([localize(s, a, 0.05).position_m for s, _, a, _ in scenes])
    np.testing.assert_allclose(batch.position_m, single, atol=1e-5)
    assert batch.ok.all()


def test_batch_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match=r"\(B, N, 2\)"):
        localize_batch(np.zeros((3, 2)), np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="azimuth_rad must broadcast"):
        localize_batch(np.zeros((3, 4, 2)), np.zeros((3, 5)), 0.1)
