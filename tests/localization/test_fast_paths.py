"""The 2-D closed forms (Levenberg–Marquardt step, covariance and eigenvalues) agree with LAPACK's general path."""

from __future__ import annotations

import numpy as np

from doanet.common.localization.ml import _step
from doanet.common.localization.model import covariance_from, last_axis_pair


def _fisher(rng: np.random.Generator, b: int) -> np.ndarray:
    """(B, 2, 2) information matrices: well conditioned, near-singular (parallel bearings), exactly singular."""
    j = rng.normal(size=(b, 6, 2))
    j[: b // 3, :, 1] = 1e-5 * j[: b // 3, :, 1] + j[: b // 3, :, 0]  # condition numbers around 1e10
    j[-3:, :, 1] = 2.0 * j[-3:, :, 0]  # rank one
    return np.asarray(np.matmul(j.transpose(0, 2, 1), j), dtype=np.float64)


def test_2d_covariance_and_eigenvalues_match_lapack() -> None:
    info = _fisher(np.random.default_rng(3), 300)
    cov, eig = covariance_from(info)
    np.testing.assert_allclose(eig, np.linalg.eigvalsh(info), rtol=1e-9, atol=1e-9 * np.abs(info).max())
    lam = np.linalg.eigvalsh(info)
    good = lam[:, 0] > 1e-12 * lam[:, 1]
    assert not good[-3:].any() and np.isnan(cov[~good]).all()
    expect = np.linalg.inv(info[good])
    scale = np.abs(expect).max(axis=(1, 2), keepdims=True)
    # At condition numbers near 1e10 either inverse is only good to about cond * eps.
    np.testing.assert_allclose(cov[good] / scale, expect / scale, atol=1e-4)
    well = slice(300 // 3, -3)
    np.testing.assert_allclose(cov[well], np.linalg.inv(info[well]), rtol=1e-9)


def test_2d_levenberg_marquardt_step_matches_lapack() -> None:
    rng = np.random.default_rng(4)
    b = 200
    res, w, jac = rng.normal(size=(b, 7)), rng.uniform(0.5, 50.0, (b, 7)), rng.normal(size=(b, 7, 2))
    lam = 10.0 ** rng.uniform(-6, 6, b)
    wj = jac * w[..., None]
    h = np.matmul(wj.transpose(0, 2, 1), jac)
    g = np.matmul(wj.transpose(0, 2, 1), res[..., None])[..., 0]
    diag = np.diagonal(h, axis1=1, axis2=2)
    damp = lam[:, None] * diag + 1e-12 * diag.sum(axis=1, keepdims=True) + 1e-300
    expect = np.linalg.solve(h + damp[..., None] * np.eye(2), g[..., None])[..., 0]
    np.testing.assert_allclose(_step((res, w, jac), lam), expect, rtol=1e-9, atol=1e-12)


def test_last_axis_pair_is_np_stack() -> None:
    rng = np.random.default_rng(5)
    for shape in [(3,), (2, 7), (4, 1, 5)]:
        a, b = rng.normal(size=shape), rng.normal(size=shape)
        out = last_axis_pair(a, b)
        assert out.shape == (*shape, 2) and np.array_equal(out, np.stack([a, b], axis=-1))
