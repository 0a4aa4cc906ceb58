"""Front/back linear arrays: where a reading and its mirror both fit a track, neither may capture it.

A linear array hears ``a`` and ``pi - a`` alike. Near its axis (endfire) the two hypotheses are a few degrees
apart and both fit the track; taking the better one every scan let a track follow the mirror branch off the
source once the source walked on past the axis (issue 11's front/back leak). The association weighs both.
"""

import math

import numpy as np

from doanet.common.geometry import Pose
from doanet.services.fusion.claims import ClaimModel, hypotheses_per_detection, pair_costs
from doanet.services.fusion.observations import Bearings, Observation
from doanet.services.fusion.weights import marginals
from tests.fusion.scenario import Scenario, run, summarize


def _linear_sensors() -> dict[str, Pose]:
    """Five linear arrays around an 11 x 9 m area, turned 60 degrees off its centre in turn (as in the benchmark)."""
    out = {}
    for k, (x, y) in enumerate(((0.3, 0.3), (10.7, 0.3), (10.7, 8.7), (0.3, 8.7), (5.5, 8.7))):
        yaw = math.atan2(4.5 - y, 5.5 - x) + math.radians(60.0) * (1 if k % 2 else -1)
        out[f"s{k}"] = Pose.from_xy_yaw(x, y, yaw, 1.0)
    return out


def test_a_source_walking_across_an_array_axis_keeps_its_track() -> None:
    # the first source crosses s2's axis near (7.6, 2.4) at 1 m/s, where s1 and s3 see it along one line
    sc = Scenario(_linear_sensors(), [[9.0, 3.0, 1.0], [3.0, 6.0, 1.0]], [[-1.0, -0.3, 0.0], [0.5, 0.0, 0.0]],
                  linear=True, duration_s=6.0)
    for seed in (1, 2):
        out, truths, _ = run(sc, seed)
        summary = summarize(out, truths, 2)
        assert summary.track_ids == 2 and summary.id_switches == 0, summary
        assert summary.false_estimates == 0, "no track leaves its source for the mirror side"
        assert summary.ospa < 0.3


def _one_sensor(azimuths_rad: list[float], det: list[int]) -> Bearings:
    obs = Observation("s0", 0, np.zeros(3), math.radians(3.0), 0.0)
    return Bearings((obs,), np.zeros(len(det), dtype=np.intp), np.array(det, dtype=np.intp),
                    np.array(azimuths_rad), None)


def test_both_hypotheses_of_a_detection_share_its_probability_by_their_likelihoods() -> None:
    model = ClaimModel()
    track = np.array([[5.0, 0.0]])
    cov = np.array([np.eye(2) * 0.0025])
    # a front/back detection whose two hypotheses lie 1 and 5 degrees either side of the track's bearing
    pair = _one_sensor([math.radians(1.0), math.radians(-5.0)], [0, 0])
    cost, d2 = pair_costs(pair, track, cov, model)
    beta = marginals(pair, cost, d2 <= model.gate)
    assert beta is not None and np.all(beta[0] > 0), "both hypotheses count"
    ratio = np.exp(-cost[0])  # likelihood ratio of each hypothesis against "missed, the reading is clutter"
    assert np.isclose(beta[0].sum(), ratio.sum() / (1.0 + ratio.sum())), "one detection: taken or missed"
    assert np.isclose(beta[0, 0] / beta[0, 1], ratio[0] / ratio[1]) and beta[0, 0] > 2 * beta[0, 1]
    assert hypotheses_per_detection(pair).tolist() == [2.0, 2.0]
    # one hypothesis alone: the folded detection's false readings are half as dense, so it is cheaper
    single = _one_sensor([math.radians(1.0)], [0])
    cost1, _ = pair_costs(single, track, cov, model)
    assert np.isclose(cost[0, 0] - cost1[0, 0], math.log(2.0))

