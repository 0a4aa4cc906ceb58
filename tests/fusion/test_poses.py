"""Pose history: interpolation, tolerance edges, settling, and the pose sigma carried into the bearing."""

import math

import numpy as np
import pytest

from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.fusion.observations import observe_all
from doanet.services.fusion.poses import PoseAt, PoseHistory

MS = 1_000_000


def _msg(t_ms: int, x: float, yaw: float = 0.0, source: str = "sim", pos_sigma: float | None = None,
         yaw_sigma: float | None = None) -> SensorPose:
    p = Pose.from_xy_yaw(x, 0.0, yaw)
    return SensorPose("a", t_ms, t_ms * MS, p.position_m, p.orientation_xyzw, pos_sigma, yaw_sigma,
                      source)  # type: ignore[arg-type]


def test_position_is_linear_and_orientation_slerped_between_bracketing_poses() -> None:
    h = PoseHistory(tolerance_ns=50 * MS)
    h.add(_msg(0, 0.0, yaw=0.0))
    h.add(_msg(100, 1.0, yaw=math.pi / 2))
    mid = h.at("a", 25 * MS)
    assert mid is not None
    assert mid.pose.position_m == pytest.approx((0.25, 0.0, 0.0))
    assert mid.pose.yaw_rad == pytest.approx(math.pi / 8)


def test_tolerance_edges_and_no_extrapolation() -> None:
    h = PoseHistory(tolerance_ns=50 * MS)
    h.add(_msg(0, 0.0))
    h.add(_msg(100, 1.0))
    at_edge = h.at("a", 150 * MS)
    assert at_edge is not None and at_edge.pose.position_m == pytest.approx((1.0, 0.0, 0.0))  # held, not extrapolated
    assert h.at("a", 150 * MS + 1) is None
    assert h.at("a", -50 * MS) is not None and h.at("a", -50 * MS - 1) is None
    assert h.at("ghost", 0) is None


def test_poses_too_far_apart_are_not_interpolated() -> None:
    h = PoseHistory(tolerance_ns=50 * MS, gap_ns=500 * MS)
    h.add(_msg(0, 0.0))
    h.add(_msg(1000, 10.0))
    near_start = h.at("a", 40 * MS)
    assert near_start is not None and near_start.pose.position_m == pytest.approx((0.0, 0.0, 0.0))
    assert h.at("a", 500 * MS) is None  # between, but nothing measured within tolerance


def test_out_of_order_poses_are_sorted_and_a_resent_pose_replaces_its_twin() -> None:
    h = PoseHistory(tolerance_ns=50 * MS)
    h.add(_msg(100, 1.0))
    h.add(_msg(0, 0.0))
    h.add(_msg(100, 2.0))
    mid = h.at("a", 50 * MS)
    assert mid is not None and mid.pose.position_m == pytest.approx((1.0, 0.0, 0.0))


def test_settled_waits_for_a_later_pose_unless_the_sensor_stands_still() -> None:
    h = PoseHistory(tolerance_ns=200 * MS)
    h.add(_msg(0, 0.0))
    assert not h.settled("a", 10 * MS)  # one pose, moving source: the next one may change the answer
    h.add(_msg(50, 0.5))
    assert h.settled("a", 40 * MS) and not h.settled("a", 60 * MS)
    h.add(_msg(100, 0.5))  # same place twice: standing still
    assert h.settled("a", 150 * MS) and not h.settled("a", 301 * MS)
    static = PoseHistory(tolerance_ns=200 * MS)
    static.add(_msg(0, 0.0, source="static"))
    assert static.settled("a", 100 * MS) and not static.settled("ghost", 0)


def test_interpolated_pose_carries_the_larger_sigma_and_yaw_sigma_widens_the_bearing() -> None:
    h = PoseHistory(tolerance_ns=50 * MS)
    h.add(_msg(0, 0.0, pos_sigma=0.01, yaw_sigma=0.02))
    h.add(_msg(100, 1.0, pos_sigma=0.03, yaw_sigma=0.01))
    at = h.at("a", 50 * MS)
    assert at is not None and at.position_sigma_m == 0.03 and at.yaw_sigma_rad == 0.02
    [obs] = observe_all([(DoaFrame("a", 1, 50 * MS, (Detection(0.3),), 0.05), at)], 2).observations
    assert obs.sigma_rad == pytest.approx(math.hypot(0.05, 0.02)) and obs.position_sigma_m == 0.03


def test_observation_rotates_into_the_world_and_mirrors_front_back() -> None:
    pose = PoseAt(Pose.from_xy_yaw(1.0, 2.0, math.pi / 2, 0.5), 0.0, 0.0)
    frame = DoaFrame("a", 1, 0, (Detection(0.2), Detection(math.pi / 2)), 0.05, "front_back")
    other = PoseAt(Pose.from_xy_yaw(0.0, 0.0, 0.0), 0.0, 0.0)
    bearings = observe_all([(frame, pose), (DoaFrame("b", 1, 0, (Detection(0.1),), 0.05), other)], 2)
    # 0.2 becomes pi/2 + 0.2 and its mirror pi - 0.2 becomes 3pi/2 - 0.2; the on-axis pi/2 is its own mirror.
    expected = np.angle(np.exp(1j * np.array([math.pi / 2 + 0.2, 1.5 * math.pi - 0.2, math.pi, 0.1])))
    assert np.allclose(bearings.azimuth_rad, expected)
    assert bearings.det.tolist() == [0, 0, 1, 0] and bearings.obs.tolist() == [0, 0, 0, 1]
    assert bearings.observations[0].position_m.tolist() == [1.0, 2.0, 0.5] and bearings.elevation_rad is None
