"""What keeps the DOA on the direct path: the noise estimate, the stream, reverberant tails, floor images."""

from __future__ import annotations

import numpy as np

from doanet.common.acoustics import Room, SimSource, make_signal, simulate_array
from doanet.common.doa import DoaProcessor, StreamState, get_array
from doanet.common.doa.peaks import prefer_direct_path
from doanet.common.doa.stft import stft
from doanet.common.doa.weighting import bin_power, later_in_run, noise_power
from tests.doa.conftest import FS_HZ, plane_wave


def test_noise_power_is_the_mean_of_white_noise_not_its_low_percentile() -> None:
    for n_mics in (4, 6):
        noise = 0.01 * np.random.default_rng(n_mics).normal(size=(n_mics, 16000))
        power = bin_power(stft(noise, 512, 128)[:, :, 10:240])
        estimate = noise_power(power, n_mics)
        assert abs(np.median(estimate / power.mean(axis=0)) - 1.0) < 0.1


def test_a_long_event_in_short_blocks_keeps_the_noise_estimate_of_the_quiet_before_it() -> None:
    arr = get_array("kinect")
    rng = np.random.default_rng(1)
    quiet = 1e-3 * rng.normal(size=(4, 4800))
    loud = plane_wave(arr, np.deg2rad(40.0), n=16000, seed=2) + 1e-3 * rng.normal(size=(4, 16000))
    proc = DoaProcessor(arr)
    before = None
    azimuths = []
    for block in np.split(np.hstack([quiet, loud]), 13, axis=1):
        result = proc.process(block)
        before = before if before is not None else result.state.noise
        azimuths += [np.rad2deg(d.azimuth_rad) for d in result.detections]
    assert proc.state.noise is not None and before is not None
    rise_db = 10 * np.log10(np.median(proc.state.noise / before))
    assert rise_db < 3.5, rise_db  # at most 3 dB/s over the 1 s event; the block's own estimate is ~40 dB up
    assert len(azimuths) >= 8 and np.allclose(azimuths, 40.0, atol=1.0), azimuths


def test_a_reverberant_tail_gives_no_doa_the_burst_does() -> None:
    rng = np.random.default_rng(7)
    arr = get_array("kinect")
    pos = np.array([2.0, 2.5, 1.2])
    src = pos + 2.0 * np.array([np.cos(np.deg2rad(-30.0)), np.sin(np.deg2rad(-30.0)), 0.0])
    x = simulate_array(Room((6.0, 5.0, 3.0), 0.6), arr.positions_m, pos, (0, 0, 0, 1),
                       [SimSource(tuple(src), make_signal("noise", FS_HZ, 0.4, rng), 0.1)], 1.0, snr_db=30.0, rng=rng)
    proc = DoaProcessor(arr)
    blocks = [proc.process(b) for b in np.split(0.5 * x / np.abs(x).max(), 10, axis=1)]
    during = [np.rad2deg(d.azimuth_rad) for b in blocks[1:5] for d in b.detections]
    assert len(during) >= 3 and abs(np.median(during) + 30.0) < 2.0, during  # single blocks may catch a reflection
    tail = blocks[6:]  # the burst ended at 0.5 s; 0.6-1.0 s is reverberation and sensor noise
    assert all(b.active_frames > 0 for b in tail)  # loud enough for the event gate ...
    assert not any(b.detections for b in tail), [b.onset_bins for b in tail]  # ... but no direct path


def test_a_muted_input_tells_nothing_of_the_noise() -> None:
    arr = get_array("kinect")
    rng = np.random.default_rng(4)
    proc = DoaProcessor(arr)
    proc.process(np.zeros((4, 1600)))  # a device that starts muted
    noisy = [proc.process(1e-2 * rng.normal(size=(4, 1600))) for _ in range(5)]
    proc.process(np.zeros((4, 1600)))  # and is muted again for a moment
    noisy.append(proc.process(1e-2 * rng.normal(size=(4, 1600))))
    expected = 1e-4 * 512 * 0.375  # white noise's bin power through the Hann window
    assert proc.state.noise is not None and 0.5 < np.median(proc.state.noise) / expected < 2.0
    assert not any(b.detections for b in noisy)  # noise alone: no onsets, no DOA


def test_a_fresh_state_is_a_fresh_stream() -> None:
    arr = get_array("kinect")
    x = plane_wave(arr, 0.3, n=3200)
    proc = DoaProcessor(arr)
    first = proc.process(x)
    assert first.state.noise is not None and first.state.onset_hold is not None
    assert proc.analyze(x, StreamState()).detections == first.detections


def test_floor_and_ceiling_images_give_way_to_the_direct_path() -> None:
    direct, image, wall = (0.9, 0.0, 0.50), (0.6, 0.0, 0.55), (-0.4, 0.0, 0.54)
    assert prefer_direct_path([image, direct], 0.8)[0] == direct  # same side, farther from broadside, as strong
    assert prefer_direct_path([image, wall, direct], 0.8) == [direct, image, wall]
    assert prefer_direct_path([image, (-0.9, 0.0, 0.5)], 0.8)[0] == image  # the other side: a different path
    assert prefer_direct_path([image, (0.9, 0.0, 0.3)], 0.8)[0] == image  # much weaker: not the direct path
    assert prefer_direct_path([direct, image], 0.8)[0] == direct
    assert prefer_direct_path([], 0.8) == []


def test_the_later_frames_of_a_run_of_onsets_weigh_less() -> None:
    weights = np.array([[1.0, 0.0, 0.5], [1.0, 0.3, 0.0], [0.2, 0.0, 0.0], [0.0, 1.0, 0.7]], dtype=np.float32)
    out = later_in_run(weights.copy(), 0.05)
    expected = np.array([[1.0, 0.0, 0.5], [0.05, 0.3, 0.0], [0.01, 0.0, 0.0], [0.0, 1.0, 0.7]], dtype=np.float32)
    assert np.allclose(out, expected)
    assert np.array_equal(later_in_run(weights.copy(), 1.0), weights)
