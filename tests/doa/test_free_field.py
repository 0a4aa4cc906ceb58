"""Two well-separated sources in a free-field (anechoic) simulation are both found."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.acoustics import Room, SimSource, make_signal, simulate_array
from doanet.common.doa import DoaConfig, DoaProcessor, get_array


@pytest.mark.parametrize("method", ["srp", "music"])
def test_two_sources_free_field(method: str) -> None:
    rng = np.random.default_rng(3)
    arr = get_array("respeaker_6mic")
    centre = np.array([4.0, 4.0, 1.5])
    truth_deg = [50.0, -70.0]
    sources = [SimSource(tuple(centre + 2.0 * np.array([np.cos(np.deg2rad(a)), np.sin(np.deg2rad(a)), 0.0])),
                         make_signal("noise", 16000, 0.9, rng), 0.05) for a in truth_deg]
    x = simulate_array(Room((8.0, 8.0, 3.0), 0.0), arr.positions_m, centre, (0, 0, 0, 1), sources, 1.0,
                       snr_db=30.0, rng=rng)
    config = DoaConfig(method=method, weighting="none", max_sources=2, min_relative=0.2)
    dets = DoaProcessor(arr, config).analyze(0.3 * x / np.abs(x).max()).detections
    found = sorted(np.rad2deg(d.azimuth_rad) for d in dets)
    assert len(found) == 2
    assert np.allclose(found, sorted(truth_deg), atol=2.0), found


def test_reverberant_room_single_source_default_config() -> None:
    rng = np.random.default_rng(5)
    arr = get_array("kinect")
    pos = np.array([2.0, 2.5, 1.2])
    src = pos + 2.0 * np.array([np.cos(np.deg2rad(35.0)), np.sin(np.deg2rad(35.0)), 0.0])
    x = simulate_array(Room((6.0, 5.0, 3.0), 0.4), arr.positions_m, pos, (0, 0, 0, 1),
                       [SimSource(tuple(src), make_signal("clap", 16000, 0.0, rng), 0.1)], 1.0, rng=rng)
    dets = DoaProcessor(arr).analyze(0.5 * x / np.abs(x).max()).detections
    assert len(dets) == 1 and abs(np.rad2deg(dets[0].azimuth_rad) - 35.0) < 3.0
