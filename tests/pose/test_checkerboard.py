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


def _hard_case(square_m: float, dist_m: float, tilt_deg: float, seed: int) -> tuple[Board, Pose, np.ndarray]:
    """A small board far away, turned ``tilt_deg`` from the camera, blurred and unevenly lit."""
    from scipy.spatial.transform import Rotation

    board = Board(9, 6, square_m)
    rot = Rotation.from_euler("yx", [tilt_deg, 5.0], degrees=True).as_matrix()
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = np.array([0.05, -0.03, 1.0]) * dist_m - rot @ (np.array([4.0, 2.5, 0.0]) * square_m)
    truth = Pose.from_matrix(m)
    noise = RenderNoise(blur_px=1.5, noise_gray=3.0, light_gradient=0.35)
    return board, truth, render_board(board, CAMERA, truth, noise, np.random.default_rng(seed))


@pytest.mark.parametrize(("square_m", "dist_m", "tilt_deg"), [(0.05, 2.5, 25.0), (0.05, 3.0, 50.0), (0.025, 2.0, 30.0)])
def test_small_tilted_blurred_boards_the_fast_classic_check_misses_are_found(
        square_m: float, dist_m: float, tilt_deg: float) -> None:
    import cv2

    from doanet.services.pose_agent.checkerboard import FIND_FLAGS

    board, truth, image = _hard_case(square_m, dist_m, tilt_deg, seed=5)
    assert not cv2.findChessboardCorners(image, board.pattern_size, flags=FIND_FLAGS)[0]  # the old path misses it
    det = detect_board(image, board, CAMERA)
    centre_err = np.linalg.norm(det.T_cam_board.inverse().position_m - np.asarray(truth.inverse().position_m))
    assert centre_err < 0.03 * dist_m
    assert (det.T_cam_board.rotation.inv() * truth.rotation).magnitude() < math.radians(1.0)


def test_the_tracker_searches_last_frames_region_and_forgets_it_when_the_board_is_gone() -> None:
    from doanet.services.pose_agent.board_tracker import BoardTracker

    board, truth, image = _hard_case(0.05, 2.0, 30.0, seed=1)
    tracker = BoardTracker(board, CAMERA)
    first = tracker.detect(image)
    assert np.linalg.norm(first.tvec - truth.position_m) < 0.03
    region = tracker.region
    assert region is not None
    u, v = first.corners_px[:, 0], first.corners_px[:, 1]
    assert region.x0 < u.min() and u.max() < region.x1 and region.y0 < v.min() and v.max() < region.y1
    assert (region.x1 - region.x0) * (region.y1 - region.y0) < 0.25 * CAMERA.size_px[0] * CAMERA.size_px[1]
    again = tracker.detect(image)
    assert np.linalg.norm(again.tvec - truth.position_m) < 0.03  # found in the region, as well as cold
    with pytest.raises(BoardNotFound):
        tracker.detect(np.full((480, 640), 128, np.uint8))
    assert tracker.region is None
    assert np.linalg.norm(tracker.detect(image).tvec - truth.position_m) < 0.03  # found again from cold


def test_the_tracker_follows_a_moving_board_without_a_detector_and_refuses_a_grid_one_square_off() -> None:
    from doanet.services.pose_agent.board_tracker import BoardTracker

    board, truth, image = _hard_case(0.025, 2.0, 30.0, seed=1)
    step = np.eye(4)
    step[:3, 3] = [0.01, -0.004, 0.005]  # the camera moved 1 cm between frames: the board shifts ~3 px
    moved = Pose.from_matrix(step @ truth.matrix())
    noise = RenderNoise(blur_px=1.5, noise_gray=3.0, light_gradient=0.35)
    second = render_board(board, CAMERA, moved, noise, np.random.default_rng(7))
    tracker = BoardTracker(board, CAMERA)
    tracker.detect(image)
    followed = tracker.detect(second)
    assert (tracker.followed, tracker.searched) == (1, 1)
    assert np.linalg.norm(followed.tvec - moved.position_m) < 0.01
    # last frame's corners one column off: the saddles twist the other way, so the detectors search again
    tracker._corners = tracker._corners + (tracker._corners[1] - tracker._corners[0])
    again = tracker.detect(second)
    assert (tracker.followed, tracker.searched) == (1, 2)
    assert np.linalg.norm(again.tvec - moved.position_m) < 0.01


def test_x_junction_clusters_point_at_the_board_and_not_at_a_plain_frame() -> None:
    from doanet.services.pose_agent.board_region import board_candidates

    board, _, image = _hard_case(0.025, 3.0, 20.0, seed=2)
    [region, *_] = board_candidates(image, board.cols * board.rows)
    assert region.x0 < 320 < region.x1 and region.y0 < 240 < region.y1
    assert region.x1 - region.x0 < 200 and 2.0 < region.spacing_px < 8.0
    assert board_candidates(np.full((480, 640), 128, np.uint8), 54) == []
    noise = np.clip(np.random.default_rng(1).normal(128, 20, (480, 640)), 0, 255).astype(np.uint8)
    assert board_candidates(noise, 54) == []  # unevenly spaced saddles: not a board, not worth the SB detector


def test_a_board_turned_60_degrees_with_3_px_squares_is_found_in_a_rectified_crop() -> None:
    import cv2

    from doanet.services.pose_agent.board_region import board_candidates
    from doanet.services.pose_agent.checkerboard import _classic_corners, _find_rectified, _sector_corners

    board, truth, image = _hard_case(0.025, 2.5, 60.0, seed=0)
    [region] = board_candidates(image, board.cols * board.rows)
    crop = image[region.y0:region.y1, region.x0:region.x1]
    for scale in (region.scale(), 1.5 * region.scale()):  # evenly enlarged, the squares stay slivers
        big = np.asarray(cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR), np.uint8)
        assert _sector_corners(big, board) is None and _classic_corners(big, board) is None
    assert _find_rectified(image, region, board) is not None
    det = detect_board(image, board, CAMERA)
    assert np.linalg.norm(det.T_cam_board.inverse().position_m - np.asarray(truth.inverse().position_m)) < 0.05


def test_lattice_steps_of_a_sheared_grid_are_its_two_steps_right_handed() -> None:
    from doanet.services.pose_agent.board_region import lattice_steps

    g1, g2 = np.array([3.0, 0.4]), np.array([-0.8, 5.0])
    i, j = np.meshgrid(np.arange(9), np.arange(6))
    points = 100.0 + i.reshape(-1, 1) * g1 + j.reshape(-1, 1) * g2
    steps = lattice_steps(points)
    assert steps is not None and np.linalg.det(steps) > 0
    assert min(np.linalg.norm(steps[0] - s * g1) for s in (1, -1)) < 0.05
    assert min(np.linalg.norm(steps[1] - s * g2) for s in (1, -1)) < 0.05


def test_uneven_light_ramps_the_brightness_across_the_image() -> None:
    board, truth, _ = _hard_case(0.05, 6.0, 0.0, seed=0)
    lit = render_board(board, CAMERA, truth, RenderNoise(0.0, 0.0, light_gradient=0.4), np.random.default_rng(0))
    even = render_board(board, CAMERA, truth, RenderNoise(0.0, 0.0), np.random.default_rng(0))
    gain = lit.astype(float) / even
    assert 0.55 < gain.min() < 0.75 and 1.25 < gain.max() < 1.45  # +-40 % at the far ends of the ramp
