"""Known-pose renderings of the board are recovered within the targets; bad frames say why."""

from __future__ import annotations

import math

import numpy as np
import pytest

from doanet.common.geometry import Pose, wrap_angle
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.chain import board_chain
from doanet.services.pose_agent.checkerboard import BoardNotFound, BoardPose, detect_board
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB
from doanet.services.pose_agent.render import RenderNoise, render_board
from doanet.services.pose_agent.sources import MeasuredPose
from tests.pose.helpers import (
    BOARD,
    CAMERA,
    T_WORLD_BOARD,
    board_fully_in_view,
    camera_of,
    random_visible_sensor_poses,
    sensor_facing_board,
)


def _render(T_world_cam: Pose, seed: int = 0) -> np.ndarray:
    return render_board(BOARD, CAMERA, T_world_cam.inverse().compose(T_WORLD_BOARD), RenderNoise(),
                        np.random.default_rng(seed))


def _recover(T_world_sensor: Pose, seed: int = 0, roll_deg: float = 0.0) -> tuple[MeasuredPose, BoardPose]:
    detection = detect_board(_render(camera_of(T_world_sensor, roll_deg), seed), BOARD, CAMERA)
    [m] = board_chain(0, detection.rvec, detection.tvec, detection.covariance, T_WORLD_BOARD, {"k": HARK_TO_RGB})
    return m, detection


def test_poses_at_1_to_3_m_are_recovered_within_the_targets() -> None:
    pos_err, yaw_err, sigmas = [], [], []
    poses = random_visible_sensor_poses(24, seed=42)
    assert min(math.dist(p.position_m, T_WORLD_BOARD.position_m) for p in poses) < 1.5
    assert max(math.dist(p.position_m, T_WORLD_BOARD.position_m) for p in poses) > 2.5
    for k, truth in enumerate(poses):
        m, _ = _recover(truth, seed=k)
        pos_err.append(math.dist(m.pose.position_m, truth.position_m))
        yaw_err.append(abs(float(wrap_angle(m.pose.yaw_rad - truth.yaw_rad))))
        sigmas.append(m.position_sigma_m)
    assert np.median(pos_err) <= 0.01
    assert math.degrees(float(np.median(yaw_err))) <= 0.3
    assert max(pos_err) < 0.03
    # the residual-based sigma is of the size of the real error (neither 0 nor wildly pessimistic)
    assert 0.2 < np.median(pos_err) / np.median(sigmas) < 5.0


def test_a_camera_rolled_half_a_turn_still_gives_the_same_pose() -> None:
    truth = sensor_facing_board(1.8, 10.0, 5.0)
    upright, _ = _recover(truth)
    assert math.dist(upright.pose.position_m, truth.position_m) < 0.01
    # upside down, OpenCV may start from the opposite corner; the reference-corner check must undo that
    rolled, det = _recover(truth, roll_deg=180.0)
    expected = camera_of(truth, 180.0).compose(HARK_TO_RGB)
    assert math.dist(rolled.pose.position_m, expected.position_m) < 0.01
    assert (rolled.pose.rotation.inv() * expected.rotation).magnitude() < math.radians(0.5)
    assert det.rms_px < 0.5


def test_a_frame_without_a_board_says_so() -> None:
    blank = np.full((480, 640), 128, np.uint8)
    with pytest.raises(BoardNotFound, match="no 9x6 checkerboard"):
        detect_board(blank, BOARD, CAMERA)


def test_a_board_partly_out_of_view_is_not_found() -> None:
    too_close = sensor_facing_board(0.45, 0.0, 0.0)
    assert not board_fully_in_view(camera_of(too_close))
    with pytest.raises(BoardNotFound):
        detect_board(_render(camera_of(too_close)), BOARD, CAMERA)


def test_an_image_of_the_wrong_size_names_both_sizes() -> None:
    with pytest.raises(BoardNotFound, match="320x240 px but the camera intrinsics are for 640x480"):
        detect_board(np.zeros((240, 320), np.uint8), BOARD, CAMERA)


def test_a_different_board_size_is_not_mistaken_for_the_board() -> None:
    image = _render(camera_of(sensor_facing_board(1.5, 0.0, 0.0)))
    with pytest.raises(BoardNotFound, match="no 7x4"):
        detect_board(image, Board(7, 4, 0.1), CAMERA)


def test_symmetric_boards_are_refused() -> None:
    with pytest.raises(ValueError, match="half turn"):
        Board(8, 6, 0.1)


def test_the_reference_corner_check_tells_the_two_ends_of_the_board_apart() -> None:
    from doanet.services.pose_agent.checkerboard import _first_square_is_white, find_corners

    image = _render(camera_of(sensor_facing_board(2.0, -20.0, 8.0)), seed=3)
    corners = find_corners(image, BOARD)
    assert not _first_square_is_white(image, corners, BOARD)
    assert _first_square_is_white(image, np.ascontiguousarray(corners[::-1]), BOARD)
