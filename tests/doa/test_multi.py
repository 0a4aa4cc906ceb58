"""Further sources in the bins the found ones leave (common/doa/multi.py)."""

from __future__ import annotations

import numpy as np

from doanet.common.acoustics import Room, SimSource, make_signal, simulate_array
from doanet.common.doa import DoaConfig, DoaProcessor, get_array
from doanet.common.doa.multi import residual_weights, steered_coherence
from doanet.common.doa.srp import mic_pairs, pair_tdoa_s
from doanet.common.doa.stft import band_bins, bin_frequencies_hz, stft
from doanet.common.geometry import unit_vector
from tests.doa.conftest import plane_wave


def test_a_plane_waves_bins_are_explained_by_its_direction_only() -> None:
    arr = get_array("kinect")
    bins = band_bins(512, 16000, (300.0, 7800.0))
    spec = stft(plane_wave(arr, np.deg2rad(30.0)), 512, 128)[:, :, bins]
    freqs, pairs = bin_frequencies_hz(512, 16000)[bins], mic_pairs(arr)
    t, f = (a.ravel() for a in np.meshgrid(np.arange(spec.shape[1]), np.arange(spec.shape[2]), indexing="ij"))
    for az, lo, hi in ((30.0, 0.99, 1.0), (-40.0, -1.0, 0.5)):
        tdoa = pair_tdoa_s(arr, pairs, np.array([unit_vector(np.deg2rad(az), 0.0)]))
        assert lo <= float(np.median(steered_coherence(spec, pairs, freqs, tdoa, t, f))) <= hi, az
    tdoa = pair_tdoa_s(arr, pairs, np.array([unit_vector(np.deg2rad(30.0), 0.0)]))
    rest = residual_weights(spec, np.ones(spec.shape[1:]), pairs, freqs, tdoa)
    assert np.count_nonzero(rest) < 0.02 * rest.size


def _two_talkers(quieter_db: float, rt60_s: float = 0.4) -> tuple[np.ndarray, list[float]]:
    """Kinect at ``rt60_s``, two noise bursts from 35 and -25 degrees, the second ``quieter_db`` dB down."""
    rng = np.random.default_rng(11)
    arr, pos, truth = get_array("kinect"), np.array([2.5, 2.0, 1.2]), [35.0, -25.0]
    sources = [SimSource(tuple(pos + 2.0 * np.array([np.cos(np.deg2rad(a)), np.sin(np.deg2rad(a)), 0.0])),
                         make_signal("noise", 16000, 0.5, rng) * 10 ** (-db / 20), 0.1)
               for a, db in zip(truth, (0.0, quieter_db), strict=True)]
    x = simulate_array(Room((6.0, 5.0, 3.0), rt60_s), arr.positions_m, pos, (0, 0, 0, 1), sources, 1.0,
                       snr_db=20.0, rng=rng)
    return 0.5 * x / np.abs(x).max(), truth


def test_quieter_second_source_in_a_room_is_found() -> None:
    x, truth = _two_talkers(4.0)  # the rule before common/doa/multi.py found only the first
    dets = DoaProcessor(get_array("kinect"), DoaConfig(max_sources=2)).analyze(x).detections
    found = [float(np.rad2deg(d.azimuth_rad)) for d in dets]
    assert len(found) == 2 and abs(found[0] - truth[0]) < 4.0 and abs(found[1] - truth[1]) < 4.0, found


def test_a_prominent_residual_peak_is_a_source_though_it_rises_little() -> None:
    # 6 dB down at RT60 0.2 s its residual peak rises less than min_relative of the first's, yet stands out of
    # the residual spectrum (min_prominence); without that test it is missed
    x, truth = _two_talkers(6.0, rt60_s=0.2)
    found = {mp: [float(np.rad2deg(d.azimuth_rad)) for d in
                  DoaProcessor(get_array("kinect"), DoaConfig(max_sources=2, min_prominence=mp)).analyze(x).detections]
             for mp in (2.3, 1e9)}
    assert len(found[1e9]) == 1, found
    assert len(found[2.3]) == 2 and all(abs(f - t) < 2.0 for f, t in zip(found[2.3], truth, strict=True)), found


def test_further_sources_leave_the_first_as_it_was() -> None:
    x, _ = _two_talkers(200.0)  # the second source 200 dB down: silent
    one = DoaProcessor(get_array("kinect"), DoaConfig(max_sources=1)).analyze(x).detections
    two = DoaProcessor(get_array("kinect"), DoaConfig(max_sources=2)).analyze(x).detections
    assert two[0] == one[0]


def test_one_source_in_free_field_gives_one_detection() -> None:
    x, truth = _two_talkers(200.0, rt60_s=0.0)
    dets = DoaProcessor(get_array("kinect"), DoaConfig(max_sources=3)).analyze(x).detections
    assert len(dets) == 1 and abs(float(np.rad2deg(dets[0].azimuth_rad)) - truth[0]) < 2.0
