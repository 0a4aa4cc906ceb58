"""Extrinsic chains against hand-computed transforms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import upright_board_pose
from doanet.services.pose_agent.chain import board_chain, chain
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB, parse_extrinsic, parse_extrinsics


def test_hark_to_rgb_maps_the_optical_frame_to_a_rep103_frame() -> None:
    # by hand: hark x (forward) = optical +z, hark y (left) = optical -x, hark z (up) = optical -y
    r = HARK_TO_RGB.rotation.as_matrix()
    np.testing.assert_allclose(r, [[0, -1, 0], [0, 0, -1], [1, 0, 0]], atol=1e-12)
    assert HARK_TO_RGB.position_m == (-0.014, 0.0, 0.0)
    # a point 1 m ahead of the hark origin is at optical (-0.014, 0, 1)
    np.testing.assert_allclose(HARK_TO_RGB.transform_points([1.0, 0.0, 0.0]), [-0.014, 0.0, 1.0], atol=1e-12)
    assert parse_extrinsic("kinect") == HARK_TO_RGB
    np.testing.assert_allclose(parse_extrinsic("-0.0140 0 0 -0.5 0.5 -0.5 -0.5").matrix(), HARK_TO_RGB.matrix(),
                               atol=1e-12)  # the thesis' tf arguments


def test_yaw_pitch_roll_specs_follow_static_transform_publisher() -> None:
    pose = parse_extrinsic(f"0.1 0.2 0.3 {math.pi / 2} 0 0")
    np.testing.assert_allclose(pose.transform_points([1.0, 0.0, 0.0]), [0.1, 1.2, 0.3], atol=1e-12)


@pytest.mark.parametrize(("spec", "message"), [
    ("kinekt", "neither a preset"), ("1 2 3", "has 3 numbers"), ("0 0 0 0 0 0 0", "quaternion is zero"),
    ("0 0 nan 0 0 0 1", "non-finite"),
])
def test_bad_specs_are_explained(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_extrinsic(spec)


def test_overrides_replace_the_default_per_sensor() -> None:
    ext = parse_extrinsics(("a", "b"), "kinect", ("b=identity", "c=0 0 1 0 0 0 1"))
    assert ext["a"] == HARK_TO_RGB and ext["b"] == Pose((0.0, 0.0, 0.0)) and ext["c"].position_m == (0, 0, 1)
    with pytest.raises(ValueError, match="SENSOR=SPEC"):
        parse_extrinsics(("a",), "kinect", ("identity",))


def test_board_chain_equals_the_hand_computed_product() -> None:
    T_world_board = upright_board_pose(1.0, 2.0, 1.5, -90.0)
    # camera 2 m in front of the board's reference corner, looking straight at it, optical axes = board axes
    rvec, tvec = np.zeros(3), np.array([0.0, 0.0, 2.0])
    [m] = board_chain(7, rvec, tvec, np.eye(6) * 1e-8, T_world_board, {"k": HARK_TO_RGB})
    # by hand: board faces -y, so the camera stands 2 m south of the corner, at (1, 0, 1.5), looking north;
    # the hark origin is 0.014 m to the camera's left (west): (0.986, 0, 1.5), heading +90 deg (north)
    np.testing.assert_allclose(m.pose.position_m, [0.986, 0.0, 1.5], atol=1e-12)
    assert m.pose.yaw_rad == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(m.pose.rotation.apply([0, 0, 1]), [0, 0, 1], atol=1e-12)  # level: z up
    assert m.t_ns == 7


def test_board_chain_sigmas_follow_the_covariance() -> None:
    T_world_board = upright_board_pose(0.0, 0.0, 1.5, -90.0)
    cov = np.diag([0.0, 0.0, 0.0, 0.0, 0.0, 0.01**2])  # 1 cm along the optical axis only
    [m] = board_chain(0, np.zeros(3), np.array([0.0, 0.0, 2.0]), cov, T_world_board, {"k": HARK_TO_RGB})
    assert m.position_sigma_m == pytest.approx(0.01, rel=1e-4) and m.yaw_sigma_rad == pytest.approx(0, abs=1e-7)
    yaw_cov = np.diag([0.0, 0.001**2, 0.0, 0.0, 0.0, 0.0])  # rotation of the board about its vertical (y) axis
    [m] = board_chain(0, np.zeros(3), np.array([0.0, 0.0, 2.0]), yaw_cov, T_world_board, {"k": HARK_TO_RGB})
    assert m.yaw_sigma_rad == pytest.approx(0.001, rel=1e-3)
    assert m.position_sigma_m == pytest.approx(2.0 * 0.001, rel=0.02)  # the camera swings on a 2 m lever


def test_chain_adds_the_lever_arm_of_the_yaw_sigma() -> None:
    base = Pose.from_xy_yaw(1.0, 1.0, math.pi / 2)
    [m] = chain(5, base, {"s": Pose((0.5, 0.0, 1.0))}, 0.02, 0.1)
    np.testing.assert_allclose(m.pose.position_m, [1.0, 1.5, 1.0], atol=1e-12)
    assert m.position_sigma_m == pytest.approx(math.hypot(0.02, 0.5 * 0.1))
    assert m.yaw_sigma_rad == 0.1 and m.t_ns == 5
