"""Births need ``min_sensors`` sensors that witness the candidate: a sensor it sits on is none.

At a sensor's own position any bearing of that sensor fits, so two other sensors' rays crossing there made a
three-sensor birth out of two rays (issue 11: a false track born 0.09 m from a sensor, 3-source benchmark).
"""

import math

import numpy as np

from doanet.services.fusion.association import AssociationSettings
from doanet.services.fusion.births import find_births
from doanet.services.fusion.claims import ClaimModel
from doanet.services.fusion.observations import Bearings, Observation

SENSORS = np.array([[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [5.0, 5.0, 1.0]])


def _births(point: tuple[float, float], s2_azimuth_rad: float) -> list[tuple[float, ...]]:
    obs = tuple(Observation(f"s{i}", 0, s, math.radians(3.0), 0.0) for i, s in enumerate(SENSORS))
    az = [math.atan2(point[1] - s[1], point[0] - s[0]) for s in SENSORS[:2]] + [s2_azimuth_rad]
    bearings = Bearings(obs, np.arange(3), np.zeros(3, dtype=np.intp), np.array(az), None)
    found = find_births(bearings, [], AssociationSettings(2, "ml", 3), ClaimModel(), np.zeros((0, 2)),
                        np.zeros((0, 2, 2)))
    return [tuple(float(v) for v in b.position_m[:2]) for b in found]


def test_two_rays_crossing_at_a_third_sensor_are_no_birth() -> None:
    # 5 cm from s2: its reading 11 degrees off the direction to the crossing still fits (the ML localizer
    # gives a three-sensor estimate there), but it witnesses nothing
    assert _births((5.02, 5.05), 1.0) == []


def test_a_source_half_a_metre_from_a_sensor_is_born() -> None:
    (born,) = _births((5.0, 4.5), -math.pi / 2)  # s2 hears it straight below itself
    assert math.dist(born, (5.0, 4.5)) < 0.1
