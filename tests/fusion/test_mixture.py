"""The sequential update's two ways with a PDA mixture (issue 11's JPDA coalescence).

Two tracks on close sources each take a good share of both sources' bearings. Combined into one bearing at
their probability-weighted mean (with their spread added to the noise), the plain combined update sharpens
the track across them as if the sensor had said where it is; it said only "one of these two", and the two
tracks were pulled together.

* Combined mean, mixture covariance (``TrackerSettings.mixture_covariance``, the default): the track moves
  as the combined update moves it, which pulls a track that drifted off its source back as far as its
  bearings say, and its covariance is the mixture's about that mean, so it stays as wide across two likely
  bearings as they are far apart.
* The full mixture (``TrackerSettings.mixture_update``, off: four sources' tracks drifted apart from their
  sources after an encounter on the tuning seeds): each hypothesis' posterior (and "neither is the track's")
  mixed and reduced to one Gaussian, mean included.
"""

import math

import numpy as np

from doanet.services.fusion.claims import ClaimModel
from doanet.services.fusion.observations import Bearings, Observation
from doanet.services.fusion.sequential import update_sequentially
from doanet.services.fusion.tracking import TrackerSettings

PRIOR_SIGMA_M = 0.5


class _State:
    def __init__(self) -> None:
        self.x = np.array([5.0, 0.0, 0.0, 0.0])
        self.p = np.diag([PRIOR_SIGMA_M**2, PRIOR_SIGMA_M**2, 0.1, 0.1])
        self.residual_rms_rad = 0.0
        self.height_m = 0.0


def _updated(azimuths_deg: list[float], mixture: bool = False, covariance: bool = False) -> _State:
    sensor = np.array([0.0, 0.0, 1.0])
    obs = (Observation("s0", 0, sensor, math.radians(5.0), 0.0),)
    n = len(azimuths_deg)
    bearings = Bearings(obs, np.zeros(n, dtype=np.intp), np.arange(n), np.radians(azimuths_deg), None)
    state = _State()
    update_sequentially([state], [True], bearings, ClaimModel(), 3, mixture, covariance)
    return state


def test_two_likely_bearings_move_the_track_as_combined_and_leave_it_wide_across_them() -> None:
    state = _updated([-8.0, 8.0], mixture=False, covariance=True)
    combined = _updated([-8.0, 8.0], mixture=False, covariance=False)
    np.testing.assert_allclose(state.x, combined.x, atol=1e-12)
    assert math.sqrt(state.p[1, 1]) >= 0.95 * PRIOR_SIGMA_M, "'one of these two' does not say where it is"
    assert math.sqrt(combined.p[1, 1]) < 0.9 * PRIOR_SIGMA_M, "the combined covariance does sharpen it"


def test_a_doubtful_bearing_pulls_the_track_as_far_as_the_combined_update() -> None:
    # 25 deg off at 5 m (about 2.3 m across, near the gate's edge): "none is the track's" is likely too.
    state = _updated([25.0], mixture=False, covariance=True)
    combined = _updated([25.0], mixture=False, covariance=False)
    full = _updated([25.0], mixture=True, covariance=False)
    np.testing.assert_allclose(state.x, combined.x, atol=1e-12)
    assert state.x[1] > 1.2 * full.x[1] > 0, "the mixture's mean lags behind (weighted by the prior)"
    assert math.sqrt(state.p[1, 1]) > 1.5 * math.sqrt(combined.p[1, 1]), "the doubt stays in the covariance"


def test_it_is_the_default() -> None:
    settings = TrackerSettings()
    assert settings.mixture_covariance and not settings.mixture_update


def test_the_full_mixture_leaves_two_bearings_either_side_as_wide_across_them() -> None:
    state = _updated([-8.0, 8.0], mixture=True)
    assert abs(state.x[1]) < 1e-6, "symmetric: neither side wins"
    assert math.sqrt(state.p[1, 1]) >= 0.95 * PRIOR_SIGMA_M, "'one of these two' does not say where it is"
    combined = _updated([-8.0, 8.0], mixture=False, covariance=False)
    assert math.sqrt(combined.p[1, 1]) < 0.9 * PRIOR_SIGMA_M, "the combined update does sharpen it"


def test_the_full_mixture_still_sharpens_on_one_bearing() -> None:
    state = _updated([8.0], mixture=True)
    assert math.sqrt(state.p[1, 1]) < 0.9 * PRIOR_SIGMA_M
    assert state.x[1] > 0.1, "pulled towards the bearing"
