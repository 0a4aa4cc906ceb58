"""Shared scene builders for the localization tests."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray


def true_bearings(sensors_m: NDArray[np.float64], source_m: NDArray[np.float64]) -> tuple[
        NDArray[np.float64], NDArray[np.float64] | None]:
    """World-frame azimuths (and elevations in 3-D) from each sensor to the source."""
    d = source_m - sensors_m
    az = np.arctan2(d[:, 1], d[:, 0])
    if sensors_m.shape[1] == 2:
        return az, None
    return az, np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
