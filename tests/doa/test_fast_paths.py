"""The fast paths equal their plain references: sparse PHAT, lag-window GCC, lookup plans, partial sorts."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.doa.arrays import get_array
from doanet.common.doa.covariance import phat_normalise
from doanet.common.doa.events import detect_events
from doanet.common.doa.peaks import median, refine_on_row
from doanet.common.doa.srp import (
    cross_spectra,
    cubic_plan,
    gcc_lags,
    gcc_window,
    lag_table,
    mic_pairs,
    pair_tdoa_s,
    sparse_phat_cross_spectra,
    srp_exact,
    srp_from_gcc,
    srp_lookup,
)
from doanet.common.doa.stft import as_slice, band_bins, bin_frequencies_hz, stft
from doanet.common.doa.weighting import noise_floor, running_max
from doanet.common.geometry import direction_from_angles as unit_vectors
from tests.doa.conftest import FS_HZ, plane_wave


def _spec_and_weights(share: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arr = get_array("kinect")
    x = plane_wave(arr, 0.4) + 0.05 * np.random.default_rng(4).normal(size=(4, 8000))
    bins = band_bins(512, FS_HZ, (300.0, 7800.0))
    spec = stft(x, 512, 128, dtype=np.float64)[:, :, bins]
    weights = (np.random.default_rng(5).random(spec.shape[1:]) < share).astype(float)
    weights[:, 3] = 0.0  # a bin that does not vote
    return spec, weights, bins


@pytest.mark.parametrize("share", [0.1, 0.8])  # gathered bins, and whole frames above DENSE_SHARE
def test_sparse_phat_cross_spectra_equal_the_dense_ones(share: float) -> None:
    spec, weights, _ = _spec_and_weights(share)
    weights[2] *= 0.5  # weights need not be binary
    pairs = mic_pairs(get_array("kinect"))
    sparse, bin_weight = sparse_phat_cross_spectra(spec, pairs, weights)
    dense = cross_spectra(phat_normalise(spec), pairs, weights)
    assert np.allclose(sparse, dense, atol=1e-6)
    assert bin_weight[3] == 0 and np.allclose(bin_weight, weights.sum(axis=0))


def test_gcc_window_equals_the_oversampled_inverse_fft_and_the_exact_srp() -> None:
    spec, weights, bins = _spec_and_weights()
    arr = get_array("kinect")
    pairs = mic_pairs(arr)
    cross, bin_weight = sparse_phat_cross_spectra(spec, pairs, weights)
    n_voting = int(np.count_nonzero(bin_weight))
    freqs = bin_frequencies_hz(512, FS_HZ)[bins]
    table, first = lag_table(freqs, 180.0, FS_HZ * 16.0)
    window = gcc_window(cross, table, n_voting)
    full = gcc_lags(cross, bins, 512, 16, n_voting)
    lags = np.arange(first, first + table.shape[1])
    assert np.allclose(window, full[:, lags % full.shape[1]], atol=1e-4)
    dirs = unit_vectors(np.linspace(-1.5, 1.5, 31), np.zeros(31))
    tdoa = pair_tdoa_s(arr, pairs, dirs)
    exact = srp_exact(cross, freqs, tdoa, (bin_weight > 0).astype(float))
    assert np.max(np.abs(srp_from_gcc(window, tdoa * FS_HZ * 16 - first) - exact)) < 2e-3


def test_direct_cubic_equals_the_lookup_plan_also_where_lags_wrap() -> None:
    rng = np.random.default_rng(6)
    gcc = rng.normal(size=(6, 40)).astype(np.float32)
    lags = rng.uniform(-90.0, 90.0, size=(6, 50))  # several periods of the 40-sample rows, both signs
    assert np.allclose(srp_from_gcc(gcc, lags), srp_lookup(gcc, cubic_plan(lags, 40)), atol=1e-6)


def test_float32_stft_matches_float64() -> None:
    x = np.random.default_rng(0).normal(size=(3, 4000))
    single, double = stft(x, 512, 128), stft(x, 512, 128, dtype=np.float64)
    assert single.dtype == np.complex64 and double.dtype == np.complex128
    assert np.max(np.abs(single - double)) < 1e-4 * np.max(np.abs(double))


def test_partial_sorts_equal_numpy() -> None:
    rng = np.random.default_rng(2)
    power = rng.exponential(size=(61, 7))
    assert np.allclose(noise_floor(power, 10.0), np.percentile(power, 10.0, axis=0) + 1e-20)
    assert np.allclose(noise_floor(power, 10.0, stride=2), np.percentile(power[::2], 10.0, axis=0) + 1e-20)
    assert np.array_equal(running_max(power), np.maximum.accumulate(power, axis=0))
    for n in (180, 181):
        assert median(power.ravel()[:n]) == pytest.approx(float(np.median(power.ravel()[:n])))


def test_vectorised_gate_equals_the_recursion() -> None:
    p = np.random.default_rng(3).uniform(-50, -30, size=200)
    for active in (False, True):
        state, ref = active, []
        for v in p:
            state = bool(v >= -46.0) if state else bool(v >= -40.0)
            ref.append(state)
        mask, end = detect_events(p, -40.0, 6.0, active)
        assert mask.tolist() == ref and end == ref[-1]


def test_refine_on_row_finds_the_vertex_of_each_peak_from_the_grid_values() -> None:
    k = np.arange(12, dtype=float)
    row = np.maximum(1.0 - (k - 3.3) ** 2, 0.5 - (k - 8.75) ** 2)  # two parabolic peaks, at 3.3 and 8.75
    (d3, v3), (d9, v9) = refine_on_row(row, [3, 9], wraps=False)
    assert (3 + d3, 9 + d9) == (pytest.approx(3.3), pytest.approx(8.75)) and (v3, v9) == (row[3], row[9])
    circle = 1.0 - np.minimum(k - 0.2, 12.0 - (k - 0.2)) ** 2  # peak at 0.2 on a wrapping row of 12
    assert refine_on_row(circle, [0], wraps=True)[0][0] == pytest.approx(0.2)
    assert refine_on_row(-((k - 11.5) ** 2), [11], wraps=False)[0][0] == 0.0  # an end of a front half-plane


def test_as_slice_refuses_gaps() -> None:
    assert as_slice(np.arange(3, 9)) == slice(3, 9)
    with pytest.raises(ValueError):
        as_slice(np.array([1, 2, 4]))
