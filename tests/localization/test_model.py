"""The measurement model: Jacobian and Fisher information against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.localization.model import (
    Problem,
    chi2,
    crb_covariance,
    fisher_information,
    jacobian,
    predict,
    wrap,
)

from .conftest import true_bearings


def _problem(dims: int, rng: np.random.Generator) -> tuple[Problem, np.ndarray]:
    sensors = rng.uniform(0.0, 10.0, (6, dims))
    source = rng.uniform(2.0, 8.0, dims)
    az, el = true_bearings(sensors, source)
    meas = az if el is None else np.concatenate([az, el])
    sig = rng.uniform(0.03, 0.1, meas.shape)
    return Problem(sensors[None], meas[None], sig[None]), source


def _numeric_hessian_of_half_chi2(problem: Problem, r: np.ndarray, h: float = 1e-4) -> np.ndarray:
    d = len(r)
    out = np.zeros((d, d))
    for i in range(d):
        for j in range(d):
            ei, ej = np.eye(d)[i] * h, np.eye(d)[j] * h
            pts = np.stack([r + ei + ej, r + ei - ej, r - ei + ej, r - ei - ej])
            f = [0.5 * chi2(problem, p[None])[0] for p in pts]
            out[i, j] = (f[0] - f[1] - f[2] + f[3]) / (4 * h * h)
    return out


@pytest.mark.parametrize("dims", [2, 3])
def test_jacobian_matches_finite_differences(dims: int, rng: np.random.Generator) -> None:
    problem, source = _problem(dims, rng)
    jac = jacobian(problem, source[None])[0]
    h = 1e-6
    cols = [predict(problem, (source + h * e)[None])[0] - predict(problem, (source - h * e)[None])[0]
            for e in np.eye(dims)]
    num = np.stack(cols, axis=1) / (2 * h)
    np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("dims", [2, 3])
def test_fisher_equals_numerical_hessian_of_log_likelihood(dims: int, rng: np.random.Generator) -> None:
    # With noise-free measurements the expected Hessian of -log L is the Hessian at the truth.
    problem, source = _problem(dims, rng)
    info = fisher_information(problem, source[None])[0]
    np.testing.assert_allclose(info, _numeric_hessian_of_half_chi2(problem, source), rtol=1e-4)


def test_fisher_2d_single_pair_analytic() -> None:
    # Two sensors at distance 1 seeing the source along perpendicular axes: F = diag(1, 1) / sigma^2.
    sensors = np.array([[[-1.0, 0.0], [0.0, -1.0]]])
    problem = Problem(sensors, np.array([[0.0, np.pi / 2]]), np.full((1, 2), 0.1))
    np.testing.assert_allclose(fisher_information(problem, np.zeros((1, 2)))[0], np.eye(2) * 100.0)
    np.testing.assert_allclose(crb_covariance(problem, np.zeros((1, 2)))[0], np.eye(2) * 0.01)


def test_position_sigma_inflates_variance_by_range() -> None:
    sensors = np.array([[[-2.0, 0.0], [0.0, -2.0]]])
    base = Problem(sensors, np.array([[0.0, np.pi / 2]]), np.full((1, 2), 0.1))
    noisy = Problem(sensors, base.measured_rad, base.sigma_rad, np.full((1, 2), 0.2))
    # sigma_eff^2 = 0.01 + (0.2 / 2)^2 = 0.02: the covariance doubles.
    origin = np.zeros((1, 2))
    np.testing.assert_allclose(crb_covariance(noisy, origin), 2 * crb_covariance(base, origin))


def test_singular_information_gives_nan_covariance() -> None:
    # A source on the line through both sensors: both bearing gradients are parallel.
    sensors = np.array([[[0.0, 0.0], [0.0, 1.0]]])
    problem = Problem(sensors, np.zeros((1, 2)), np.full((1, 2), 0.1))
    assert np.all(np.isnan(crb_covariance(problem, np.array([[0.0, 3.0]]))))
    assert np.all(np.isfinite(crb_covariance(problem, np.array([[3.0, 0.0]]))))


def test_wrap_range() -> None:
    a = wrap(np.array([np.pi, -np.pi, 3 * np.pi + 0.1, -0.1]))
    np.testing.assert_allclose(a, [np.pi, np.pi, -np.pi + 0.1, -0.1])  # (-pi, pi], DESIGN.md
