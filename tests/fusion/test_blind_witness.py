"""A linear array next to a birth candidate is no witness: both its front and back bearings fit there.

Issue 11's e2e two-source test failed now and then on a ghost born behind a kinect, 0.47 m from it: two
other sensors' rays (of the two different sources) crossed there, and the kinect's mirror hypothesis of the
walker's bearing 'confirmed' it as a third sensor. Seen from 0.5 m, the point's position (to a few tenths of
a metre from the far sensors) spans tens of degrees: any bearing of the kinect, front or back, fits.
"""

import math

import numpy as np

from doanet.services.fusion.association import AssociationSettings
from doanet.services.fusion.births import find_births
from doanet.services.fusion.claims import ClaimModel
from doanet.services.fusion.observations import Bearings, Observation

SENSORS = np.array([[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [5.0, 5.0, 1.0]])  # s2: a linear array along y


def _births(point: tuple[float, float], twins: bool, sensors: np.ndarray = SENSORS) -> list[tuple[float, ...]]:
    """Every sensor hears ``point``; s2 with its mirror hypothesis (a -> pi - a) too if ``twins``."""
    obs = tuple(Observation(f"s{i}", 0, s, math.radians(3.0), 0.0) for i, s in enumerate(sensors))
    az = [math.atan2(point[1] - s[1], point[0] - s[0]) for s in sensors]
    rows = sorted(list(range(len(sensors))) + ([2] if twins else []))
    azimuths = az[:3] + ([math.pi - az[2]] if twins else []) + az[3:]
    bearings = Bearings(obs, np.array(rows), np.zeros(len(rows), dtype=np.intp), np.array(azimuths), None)
    found = find_births(bearings, [], AssociationSettings(2, "ml", 3), ClaimModel(), np.zeros((0, 2)),
                        np.zeros((0, 2, 2)))
    return [tuple(float(v) for v in b.position_m[:2]) for b in found]


def test_a_linear_array_half_a_metre_away_does_not_witness_a_birth() -> None:
    assert _births((5.3, 4.6), twins=True) == []


def test_a_full_azimuth_sensor_half_a_metre_away_does() -> None:
    (born,) = _births((5.3, 4.6), twins=False)
    assert math.dist(born, (5.3, 4.6)) < 0.1


def test_a_linear_array_three_metres_away_witnesses_a_birth() -> None:
    (born,) = _births((4.0, 2.2), twins=True)
    assert math.dist(born, (4.0, 2.2)) < 0.1


def test_a_linear_array_sitting_on_a_candidate_is_discounted_once() -> None:
    """Within ``WITNESS_RANGE_M`` and blind: one witness fewer, not two (three far sensors still witness it)."""
    (born,) = _births((5.08, 4.94), twins=True, sensors=np.vstack([SENSORS, [[5.0, 10.0, 1.0]]]))
    assert math.dist(born, (5.08, 4.94)) < 0.1
