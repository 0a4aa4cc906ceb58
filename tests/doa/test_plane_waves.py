"""Every array and method finds a synthetic plane wave within 0.5 degree (and its elevation where it can)."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.doa import DoaConfig, DoaProcessor, get_array
from tests.doa.conftest import angle_between_deg, plane_wave

AZ_ONLY = ["kinect", "respeaker_4mic", "respeaker_6mic"]


def _directions(name: str) -> list[tuple[float, float]]:
    arr = get_array(name)
    front_only = arr.ambiguity == "front_back"
    azs = np.arange(-85.0, 86.0, 17.0) if front_only else np.arange(-179.0, 180.0, 29.0)
    els = [-40.0, 0.0, 35.0, 65.0] if arr.measures_elevation else [0.0]
    out = []
    for az in azs:
        for el in els:
            u = np.array([np.cos(np.deg2rad(el)) * np.cos(np.deg2rad(az)),
                          np.cos(np.deg2rad(el)) * np.sin(np.deg2rad(az)), np.sin(np.deg2rad(el))])
            if arr.half_space is None or u @ np.asarray(arr.half_space) > 0.05:
                out.append((float(np.deg2rad(az)), float(np.deg2rad(el))))
    return out


@pytest.mark.parametrize("method", ["srp", "music"])
@pytest.mark.parametrize("name", [*AZ_ONLY, "nao_v4", "composite_3d"])
def test_plane_wave_found_within_half_a_degree(name: str, method: str) -> None:
    arr = get_array(name)
    proc = DoaProcessor(arr, DoaConfig(method=method, weighting="none"))
    dirs = _directions(name)
    if method == "music" and arr.measures_elevation:
        dirs = dirs[:: max(1, len(dirs) // 6)]  # NormMUSIC on a 3D grid is slow; a spread-out subset
    for k, (az, el) in enumerate(dirs):
        result = proc.analyze(plane_wave(arr, az, el, seed=k))
        assert len(result.detections) == 1
        det = result.detections[0]
        assert (det.elevation_rad is None) == (not arr.measures_elevation)
        err = angle_between_deg(az, el, det.azimuth_rad, det.elevation_rad or 0.0)
        assert err < 0.5, f"{name}/{method}: true ({np.rad2deg(az):.1f}, {np.rad2deg(el):.1f}) err {err:.2f} deg"
        assert -np.pi < det.azimuth_rad <= np.pi
        assert 0.9 < det.score <= 1.0


def test_front_back_array_reports_the_front_half_plane() -> None:
    arr = get_array("kinect")
    behind = np.deg2rad(150.0)  # its mirror pi - az = 30 degrees is what a linear array can report
    det = DoaProcessor(arr, DoaConfig(weighting="none")).analyze(plane_wave(arr, behind)).detections[0]
    assert abs(np.rad2deg(det.azimuth_rad) - 30.0) < 0.5


def test_kinect_sign_convention_left_is_positive_azimuth() -> None:
    arr = get_array("kinect")
    # a source on the left (+y) reaches mic D (y = +0.115) first: positive azimuth
    x = plane_wave(arr, np.deg2rad(60.0))
    det = DoaProcessor(arr, DoaConfig(weighting="none")).analyze(x).detections[0]
    assert det.azimuth_rad > 0
    lag = np.argmax(np.correlate(x[3], x[0], mode="full")) - (x.shape[1] - 1)
    assert lag < 0  # channel 3 (mic D) leads channel 0 (mic A)
