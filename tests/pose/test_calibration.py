"""Eq. 6.1, the error statistics, pairing without extrapolation, and the simulated section-6.2 experiment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from doanet.common.calibration import angle_classes, error_stats, plane_normal_error
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.calibrate.pairs import Pairer, load_pairs, pair_errors, save_pairs
from doanet.services.calibrate.simulate import SimSetup, simulate
from tests.pose.helpers import BOARD, T_WORLD_BOARD


def test_eq_6_1_by_hand() -> None:
    # speaker 2 m ahead and 2 m to the left (45 deg), 1 m above: the plane method ignores the height
    e = plane_normal_error([math.radians(40.0), math.radians(50.0), 0.0], [[2, 2, 1], [2, 2, -1], [1, 0, 0]])
    np.testing.assert_allclose(np.degrees(e), [-5.0, 5.0, 0.0], atol=1e-9)
    assert np.isnan(plane_normal_error([0.3], [[0.0, 0.0, 2.0]])[0])  # speaker on the axis: no plane


def test_eq_6_1_equals_the_wrapped_azimuth_difference() -> None:
    rng = np.random.default_rng(0)
    az, spk = rng.uniform(-np.pi, np.pi, 200), rng.normal(size=(200, 3))
    expected = np.angle(np.exp(1j * (az - np.arctan2(spk[:, 1], spk[:, 0]))))
    np.testing.assert_allclose(plane_normal_error(az, spk), expected, atol=1e-9)


def test_error_stats_of_a_known_gaussian() -> None:
    e = np.random.default_rng(1).normal(0.01, 0.05, 20000)
    s = error_stats(e)
    assert s.bias_rad == pytest.approx(0.01, abs=0.002) and s.std_rad == pytest.approx(0.05, rel=0.02)
    assert s.sigma_rad == pytest.approx(math.hypot(0.01, 0.05), rel=0.02)
    assert s.mean_abs_rad == pytest.approx(0.05 * math.sqrt(2 / math.pi), rel=0.05)
    assert s.robust_sigma_rad == pytest.approx(0.05, rel=0.03)
    assert s.sigma_ci95_rad[0] < s.sigma_rad < s.sigma_ci95_rad[1]
    with pytest.raises(ValueError, match="at least 2"):
        error_stats([0.1, np.nan])


def test_the_95_percent_interval_covers_about_95_percent() -> None:
    rng = np.random.default_rng(2)
    hits = [lo <= 0.1 <= hi for lo, hi in (error_stats(rng.normal(0, 0.1, 50)).sigma_ci95_rad for _ in range(400))]
    assert 0.91 < np.mean(hits) < 0.99


def test_angle_classes_group_by_estimated_angle() -> None:
    classes = angle_classes(np.radians([1.0, 4.0, -6.0, 12.0]), np.radians([1.0, -3.0, 2.0, 4.0]), math.radians(5))
    assert [(round(math.degrees(c.center_rad)), c.n) for c in classes] == [(-5, 1), (0, 1), (5, 1), (10, 1)]
    assert classes[2].mean_abs_rad == pytest.approx(math.radians(3.0))


def _pose(t_ns: int, x: float) -> SensorPose:
    return SensorPose("k", 0, t_ns, (x, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def _doa(t_ns: int, az: float, *more: float) -> DoaFrame:
    dets = (Detection(az, power_db=60.0), *(Detection(a, power_db=30.0) for a in more))
    return DoaFrame("k", 0, t_ns, dets, 0.1)


def test_pairs_interpolate_between_poses_and_never_extrapolate() -> None:
    pairer = Pairer("k", max_gap_ns=100)
    pairer.add_pose(_pose(0, 0.0))
    pairer.add_doa(_doa(50, 0.2, 1.0))  # waits for a later pose
    assert pairer.pairs == []
    pairer.add_pose(_pose(100, 1.0))
    [pair] = pairer.pairs
    assert pair.pose.position_m == pytest.approx((0.5, 0.0, 0.0)) and pair.azimuth_rad == 0.2  # the strongest
    pairer.add_pose(_pose(400, 4.0))
    pairer.add_doa(_doa(250, 0.1))  # poses 300 ns apart around it: the board was lost
    pairer.add_doa(_doa(-10, 0.1))  # before the first pose
    pairer.add_doa(DoaFrame("k", 0, 390, (), 0.1))
    pairer.add_doa(_doa(500, 0.1))
    pairer.finish()
    assert len(pairer.pairs) == 1
    assert pairer.dropped == {"pose_gap": 1, "no_pose_before": 1, "no_detection": 1, "no_pose_after": 1}


def test_pairs_round_trip_through_a_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pairer = Pairer("k", 100)
    pairer.add_pose(_pose(0, 1.0))
    pairer.add_doa(_doa(0, 0.3))
    save_pairs(pairer.pairs, tmp_path / "p.jsonl")
    assert load_pairs(tmp_path / "p.jsonl") == pairer.pairs
    (tmp_path / "bad.jsonl").write_text('{"t_ns": 1}\n')
    with pytest.raises(ValueError, match=r"bad\.jsonl:1: not a pair"):
        load_pairs(tmp_path / "bad.jsonl")


def test_the_simulated_experiment_reports_the_true_spread() -> None:
    speaker = tuple(T_WORLD_BOARD.transform_points(BOARD.square_center(*BOARD.center_white_square())))
    result = simulate(SimSetup(BOARD, T_WORLD_BOARD, speaker, sigma_deg=4.0, n_stops=60, seed=5))  # type: ignore[arg-type]
    assert result.boards_found >= 50 and len(result.pairs) == result.boards_found
    reported = error_stats(pair_errors(result.pairs, speaker))  # type: ignore[arg-type]
    true = error_stats(result.true_errors_rad)
    assert reported.sigma_rad == pytest.approx(true.std_rad, rel=0.15)
    assert math.degrees(reported.sigma_rad) == pytest.approx(4.0, rel=0.3)
    # the checkerboard ground truth itself is far better than the DOAs it judges
    assert np.max(np.abs(pair_errors(result.pairs, speaker) - result.true_errors_rad)) < math.radians(0.3)  # type: ignore[arg-type]


def test_a_wrong_extrinsic_shows_as_a_bias() -> None:
    speaker = tuple(T_WORLD_BOARD.transform_points(BOARD.square_center(*BOARD.center_white_square())))
    setup = SimSetup(BOARD, T_WORLD_BOARD, speaker, sigma_deg=1.0, n_stops=15, seed=6)  # type: ignore[arg-type]
    result = simulate(setup)
    rotated = [type(p)(p.t_ns, p.sensor_id, p.azimuth_rad, p.pose.compose(Pose.from_xy_yaw(0, 0, math.radians(3))))
               for p in result.pairs]
    assert math.degrees(error_stats(pair_errors(rotated, speaker)).bias_rad) == pytest.approx(3.0, abs=0.6)  # type: ignore[arg-type]


def test_the_simulated_experiment_can_hear_through_the_audio_pipeline() -> None:
    speaker = tuple(T_WORLD_BOARD.transform_points(BOARD.square_center(*BOARD.center_white_square())))
    setup = SimSetup(BOARD, T_WORLD_BOARD, speaker, n_stops=12, seed=2, rt60_s=0.3)  # type: ignore[arg-type]
    result = simulate(setup)
    assert len(result.pairs) >= 10 and result.true_errors_rad.size == len(result.pairs)
    # a simulated Kinect near broadside, 1.2-3 m away: the pipeline's own spread, a fraction of a degree
    assert 0.0 < math.degrees(error_stats(result.true_errors_rad).sigma_rad) < 2.0
    reported = error_stats(pair_errors(result.pairs, speaker))  # type: ignore[arg-type]
    assert math.degrees(abs(reported.sigma_rad - error_stats(result.true_errors_rad).sigma_rad)) < 0.3
