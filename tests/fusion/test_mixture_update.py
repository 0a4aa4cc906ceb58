"""PDA update as a mixture: two equally likely bearings either side of a track do not sharpen it across them.

The track's bearing at a sensor is one of two detections, 8 deg either side of its prediction, about
equally likely. Combined into one bearing at their mean (with their spread added to the noise), they
sharpened the track across the bearings as if the sensor had said where it is; it had only said "one of
these two", and two tracks on close sources, each sharpened on the midpoint of both sources' bearings,
were pulled together (JPDA coalescence, issue 11). Mixed as the posterior of each hypothesis (and of
"neither is the track's"), reduced to one Gaussian, the track keeps its width across the bearings.
``TrackerSettings.mixture_update`` (off by default: it hurt four sources on the tuning seeds).
"""

import math

import numpy as np

from doanet.services.fusion.claims import ClaimModel
from doanet.services.fusion.observations import Bearings, Observation
from doanet.services.fusion.sequential import update_sequentially

PRIOR_SIGMA_M = 0.5


class _State:
    def __init__(self) -> None:
        self.x = np.array([5.0, 0.0, 0.0, 0.0])
        self.p = np.diag([PRIOR_SIGMA_M**2, PRIOR_SIGMA_M**2, 0.1, 0.1])
        self.residual_rms_rad = 0.0
        self.height_m = 0.0


def _updated(azimuths_deg: list[float], mixture: bool = True) -> _State:
    sensor = np.array([0.0, 0.0, 1.0])
    obs = (Observation("s0", 0, sensor, math.radians(5.0), 0.0),)
    n = len(azimuths_deg)
    bearings = Bearings(obs, np.zeros(n, dtype=np.intp), np.arange(n), np.radians(azimuths_deg), None)
    state = _State()
    update_sequentially([state], [True], bearings, ClaimModel(), 3, mixture)
    return state


def test_two_bearings_either_side_leave_the_track_as_wide_across_them() -> None:
    state = _updated([-8.0, 8.0])
    assert abs(state.x[1]) < 1e-6, "symmetric: neither side wins"
    assert math.sqrt(state.p[1, 1]) >= 0.95 * PRIOR_SIGMA_M, "'one of these two' does not say where it is"
    combined = _updated([-8.0, 8.0], mixture=False)
    assert math.sqrt(combined.p[1, 1]) < 0.9 * PRIOR_SIGMA_M, "the default (combined) update does sharpen it"


def test_one_bearing_still_sharpens_the_track() -> None:
    state = _updated([8.0])
    assert math.sqrt(state.p[1, 1]) < 0.9 * PRIOR_SIGMA_M
    assert state.x[1] > 0.1, "pulled towards the bearing"
