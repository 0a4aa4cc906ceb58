"""Event gate: threshold, hysteresis and state carried across blocks."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.doa import DoaConfig, DoaProcessor, get_array
from doanet.common.doa.events import detect_events, frame_power_db


def test_hysteresis_opens_at_threshold_and_closes_below_the_band() -> None:
    power = np.array([-70, -41, -40, -43, -45, -46.5, -40.5, -39, -47, -44])
    mask, active = detect_events(power, threshold_db=-40.0, hysteresis_db=6.0)
    assert mask.tolist() == [False, False, True, True, True, False, False, True, False, False]
    assert active is False


def test_state_carries_over_blocks() -> None:
    mask, active = detect_events(np.array([-43.0, -44.0]), -40.0, 6.0, active=True)
    assert mask.all() and active
    mask, active = detect_events(np.array([-43.0, -44.0]), -40.0, 6.0, active=False)
    assert not mask.any() and not active


def test_zero_hysteresis_is_a_plain_threshold_and_negative_is_refused() -> None:
    mask, _ = detect_events(np.array([-39.0, -41.0, -40.0]), -40.0, 0.0)
    assert mask.tolist() == [True, False, True]
    with pytest.raises(ValueError):
        detect_events(np.zeros(3), -40.0, -1.0)


def test_frame_power_is_dbfs_of_the_band() -> None:
    nfft, fs = 512, 16000
    t = np.arange(nfft) / fs
    x = np.sin(2 * np.pi * 1000.0 * t)  # full-scale sine: mean square 0.5, -3 dBFS
    spec = np.fft.rfft(x * np.hanning(nfft + 1)[:-1])
    db = frame_power_db((np.abs(spec) ** 2)[None, :], nfft)
    assert abs(db[0] - 10 * np.log10(0.5)) < 0.3


def test_processor_gate_silence_gives_no_detection_and_streams_state() -> None:
    arr = get_array("kinect")
    proc = DoaProcessor(arr, DoaConfig(threshold_db=-30.0, hysteresis_db=10.0))
    quiet = 1e-4 * np.random.default_rng(0).normal(size=(4, 8000))
    result = proc.process(quiet)
    assert result.detections == () and result.active_frames == 0 and not proc.state.event_active
    loud = 0.3 * np.random.default_rng(1).normal(size=(4, 8000))
    assert proc.process(loud).active_frames > 0 and proc.state.event_active
