"""Lower-level cores: lag-domain SRP equals the frequency-domain sum; vectorised peak hold equals a loop."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.doa.arrays import get_array
from doanet.common.doa.covariance import phat_normalise
from doanet.common.doa.srp import cross_spectra, gcc_lags, mic_pairs, pair_tdoa_s, srp_exact, srp_from_gcc
from doanet.common.doa.stft import band_bins, bin_frequencies_hz, stft
from doanet.common.doa.weighting import decaying_peak_hold, onset_weights
from doanet.common.geometry import direction_from_angles as unit_vectors
from tests.doa.conftest import FS_HZ, plane_wave


def test_gcc_lookup_matches_frequency_domain_srp() -> None:
    arr = get_array("respeaker_4mic")
    x = plane_wave(arr, 0.7) + 0.05 * np.random.default_rng(2).normal(size=(4, 8000))
    bins = band_bins(512, FS_HZ, (300.0, 7800.0))
    spec = stft(x, 512, 256)[:, :, bins]
    pairs = mic_pairs(arr)
    cross = cross_spectra(phat_normalise(spec), pairs)
    dirs = unit_vectors(np.linspace(-np.pi, np.pi, 37), np.zeros(37))
    tdoa = pair_tdoa_s(arr, pairs, dirs)
    exact = srp_exact(cross, bin_frequencies_hz(512, FS_HZ)[bins], tdoa, np.ones(bins.size))
    fast = srp_from_gcc(gcc_lags(cross, bins, 512, 16, bins.size), tdoa * FS_HZ * 16)
    assert np.max(np.abs(exact - fast)) < 2e-3
    assert np.argmax(fast) == np.argmin(np.abs(np.linspace(-np.pi, np.pi, 37) - 0.7))


@pytest.mark.parametrize("decay", [0.8, 0.05])  # 0.05: the frames are taken in two runs of gains
def test_peak_hold_matches_a_loop(decay: float) -> None:
    rng = np.random.default_rng(1)
    power, init = rng.exponential(size=(30, 5)), np.full(5, 0.1)
    ref = np.zeros_like(power)
    acc = init.copy()
    for t in range(power.shape[0]):
        ref[t] = acc
        acc = np.maximum(acc * decay, power[t])
    assert np.allclose(decaying_peak_hold(power, decay, init), ref, rtol=1e-12, atol=0)


def test_onset_weights_keep_the_onset_not_the_steady_tail() -> None:
    power = np.full((20, 3), 1e-4)
    power[5:, :] = 1.0  # a step: frame 5 is the onset, later frames are steady
    weights, hold = onset_weights(power, np.full(3, 1e-4))
    assert weights[5].all() and not weights[:5].any() and not weights[7:].any()
    assert np.allclose(hold, 1.0 - 1e-4)  # the memory is of the power above the noise


def test_graded_onset_weights_favour_the_first_frames_of_a_rise() -> None:
    power = np.full((20, 3), 1e-4)
    power[5:9, :] = [[0.01], [0.05], [0.2], [1.0]]  # a frame filling with sound over four hops, then steady
    power[9:, :] = 1.0
    binary, _ = onset_weights(power, np.full(3, 1e-4))
    graded, _ = onset_weights(power, np.full(3, 1e-4), full_ratio=100.0)
    assert np.array_equal(graded > 0, binary > 0)  # the same bins vote ...
    assert graded[5, 0] == 1.0  # ... the first, rising from the noise, in full ...
    # ... the later ones by how much they rise over the previous frame's power (the memory), of 100: 5x, 4x, 5x
    assert np.allclose(graded[6:9], np.array([[0.05], [0.04], [0.05]]), rtol=0.03)
