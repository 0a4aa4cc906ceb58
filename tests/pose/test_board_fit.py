"""The model fit of services/pose_agent/board_fit.py: boards whose X-junctions the blur took, and no others."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_region import MIN_SHARE, board_candidates
from doanet.services.pose_agent.camera import kinect_rgb_camera
from doanet.services.pose_agent.checkerboard import BoardNotFound, detect_board
from doanet.services.pose_agent.render import RenderNoise, render_board

CAMERA = kinect_rgb_camera()
#: The board evaluation seed 1 of benchmarks/pose_detect.py missed before the fit: 25 mm squares at 3.07 m,
#: turned 51 degrees, 1.8 px of blur (squares 2.4 px across the turn).
STRIPED = np.array([[0.62088733, 0.09291773, 0.77837344, -0.33442124],
                    [-0.17413527, 0.98448961, 0.02138028, -0.04254506],
                    [-0.76431396, -0.14881701, 0.62743738, 3.07057329],
                    [0.0, 0.0, 0.0, 1.0]])
NOISE = RenderNoise(blur_px=1.8, noise_gray=2.4, light_gradient=0.24)


def _camera_position(pose: Pose) -> np.ndarray:
    return np.asarray(pose.inverse().position_m, dtype=float)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_board_blurred_into_stripes_is_found_by_the_fit_alone(seed: int) -> None:
    board, truth = Board(9, 6, 0.025), Pose.from_matrix(STRIPED)
    image = render_board(board, CAMERA, truth, NOISE, np.random.default_rng(seed))
    # too few X-junctions survive for the corner detectors' stages to even try
    assert board_candidates(image, 54, min_share=MIN_SHARE) == []
    det = detect_board(image, board, CAMERA)
    assert np.linalg.norm(_camera_position(det.T_cam_board) - _camera_position(truth)) < 0.15
    angle = np.degrees(np.arccos(np.clip((np.trace(det.T_cam_board.matrix()[:3, :3].T @ STRIPED[:3, :3]) - 1) / 2,
                                         -1, 1)))
    assert angle < 2.0  # the right end of the board: a half turn would be 180 degrees off


@pytest.mark.parametrize("size", [(10, 5), (8, 5), (9, 8)])
def test_a_blurred_board_of_another_size_is_not_taken_for_the_board(size: tuple[int, int]) -> None:
    other = Board(size[0], size[1], 0.025)
    centre = np.array([(other.cols - 1) / 2, (other.rows - 1) / 2, 0.0]) * other.square_m
    m = STRIPED.copy()
    m[:3, 3] = np.array([0.0, 0.0, 2.6]) - m[:3, :3] @ centre
    image = render_board(other, CAMERA, Pose.from_matrix(m), NOISE, np.random.default_rng(3))
    with pytest.raises(BoardNotFound):
        detect_board(image, Board(9, 6, 0.025), CAMERA)


def test_the_tracker_goes_to_the_fit_first_for_a_board_the_fit_found() -> None:
    from scipy.spatial.transform import Rotation

    from doanet.services.pose_agent.board_tracker import BoardTracker

    board, rng = Board(9, 6, 0.025), np.random.default_rng(4)
    step = np.eye(4)
    step[:3, :3], step[:3, 3] = Rotation.from_euler("y", 0.5, degrees=True).as_matrix(), [0.01, 0.0, 0.0]
    tracker = BoardTracker(board, CAMERA)
    for m in (STRIPED, step @ STRIPED):
        det = tracker.detect(render_board(board, CAMERA, Pose.from_matrix(m), NOISE, rng))
        assert tracker.region is not None and tracker.region.fitted
        assert np.linalg.norm(_camera_position(det.T_cam_board) - _camera_position(Pose.from_matrix(m))) < 0.15
    assert tracker.searched == 2


#: A board tuning seed 3 of benchmarks/pose_detect.py found from the wrong end when one pair of squares decided
#: it: 25 mm squares at 2.67 m, turned 40 degrees, 2 px of blur.
WRONG_END = np.array([[0.76301786, -0.0927321, -0.63969094, 0.06901238],
                      [0.06514508, 0.9956489, -0.06662867, -0.08259217],
                      [0.6430862, 0.00916615, 0.76573894, 2.67351701],
                      [0.0, 0.0, 0.0, 1.0]])


@pytest.mark.parametrize("seed", [3, 4, 12])  # noise draws the one-pair check read from the wrong end (8 in 30)
def test_every_square_votes_for_the_board_s_reference_end(seed: int) -> None:
    from doanet.services.pose_agent.checkerboard import _first_square_is_white, find_corners

    board = Board(9, 6, 0.025)
    noise = RenderNoise(blur_px=1.95, noise_gray=2.4, light_gradient=0.17)
    image = render_board(board, CAMERA, Pose.from_matrix(WRONG_END), noise, np.random.default_rng(seed))
    corners = find_corners(image, board)
    assert not _first_square_is_white(image, corners, board)
    assert _first_square_is_white(image, np.ascontiguousarray(corners[::-1]), board)
    det = detect_board(image, board, CAMERA)
    assert np.linalg.norm(_camera_position(det.T_cam_board) - _camera_position(Pose.from_matrix(WRONG_END))) < 0.1
