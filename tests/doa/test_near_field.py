"""Near-field steering (SrpSpectrum with DoaConfig.near_field_ranges_m): a source 0.5 m from a Kinect."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.acoustics import Room, SimSource, make_signal, simulate_array
from doanet.common.doa import DoaConfig, DoaProcessor, get_array
from doanet.common.doa.spectra import range_resolvable


def _near_error_deg(config: DoaConfig, az_deg: float) -> float:
    """Azimuth error of a noise burst 0.5 m from a Kinect in free field, degrees."""
    rng = np.random.default_rng(2)
    arr, pos = get_array("kinect"), np.array([3.0, 2.5, 1.5])
    src = pos + 0.5 * np.array([np.cos(np.deg2rad(az_deg)), np.sin(np.deg2rad(az_deg)), 0.0])
    x = simulate_array(Room((6.0, 5.0, 3.0), 0.0), arr.positions_m, pos, (0, 0, 0, 1),
                       [SimSource(tuple(src), make_signal("noise", 16000, 0.5, rng), 0.1)], 1.0, snr_db=40.0, rng=rng)
    det = DoaProcessor(arr, config).analyze(0.5 * x / np.abs(x).max()).detections[0]
    return abs(float(np.rad2deg(det.azimuth_rad)) - az_deg)


@pytest.mark.parametrize("az_deg", [-60.0, 50.0])
def test_near_source_is_found_with_near_field_steering(az_deg: float) -> None:
    near, plane = _near_error_deg(DoaConfig(), az_deg), _near_error_deg(DoaConfig(near_field_ranges_m=()), az_deg)
    assert near < 0.5 and near < plane, (near, plane)


def test_only_arrays_that_tell_range_from_bearing_steer_near_field() -> None:
    assert range_resolvable(get_array("kinect")) and range_resolvable(get_array("respeaker_6mic"))
    assert not range_resolvable(get_array("nao_v4"))  # 3 time differences for azimuth, elevation and range
    with pytest.raises(ValueError, match="near_field_ranges_m"):
        DoaConfig(near_field_ranges_m=(0.5, -1.0))
