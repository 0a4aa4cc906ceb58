"""Saddle-point corner refinement: blurred, small, tilted squares give corners within a few hundredths of a px."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.corners import grid_axes, refine_saddles
from doanet.services.pose_agent.render import RenderNoise, render_board
from tests.pose.helpers import CAMERA

SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.005)


def _view(board: Board, dist_m: float, tilt_deg: float, blur_px: float) -> tuple[np.ndarray, np.ndarray]:
    """A rendered image and the true corners (N, 2) px of ``board`` ``dist_m`` ahead, turned ``tilt_deg``."""
    rot = cv2.Rodrigues(np.array([0.1, np.radians(tilt_deg), 0.05]))[0]
    t = np.array([0.03, -0.02, 1.0]) * dist_m - rot @ (np.array([4.0, 2.5, 0.0]) * board.square_m)
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, t
    image = render_board(board, CAMERA, Pose.from_matrix(m), RenderNoise(blur_px, 3.0, 0.3), np.random.default_rng(4))
    truth, _ = cv2.projectPoints(board.object_points(), cv2.Rodrigues(rot)[0], t, CAMERA.matrix, CAMERA.distortion)
    return image, truth.reshape(-1, 2)


def _rms(points: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((points.reshape(-1, 2) - truth) ** 2, axis=1))))


@pytest.mark.parametrize(("square_m", "dist_m", "tilt_deg", "blur_px", "limit_px"),
                         [(0.05, 1.5, 10.0, 0.8, 0.05), (0.025, 2.5, 45.0, 1.5, 0.16), (0.05, 3.0, 55.0, 2.0, 0.16)])
def test_corners_started_half_a_pixel_off_end_near_the_truth(square_m: float, dist_m: float, tilt_deg: float,
                                                            blur_px: float, limit_px: float) -> None:
    board = Board(9, 6, square_m)
    image, truth = _view(board, dist_m, tilt_deg, blur_px)
    start = truth + np.random.default_rng(0).uniform(-0.5, 0.5, truth.shape)
    refined = refine_saddles(image, start, grid_axes(truth, board.rows, board.cols))
    # heavy blur on 4 px squares mixes the white rim into the outer corners' windows: they end 0.2-0.35 px off
    assert _rms(refined, truth) < limit_px
    half = max(2, int(0.4 * np.linalg.norm(grid_axes(truth, board.rows, board.cols), axis=2).min()))
    subpix = cv2.cornerSubPix(image, start.astype(np.float32).reshape(-1, 1, 2), (half, half), (-1, -1),
                              SUBPIX_CRITERIA)
    assert _rms(refined, truth) < 0.7 * _rms(subpix, truth)  # and clearly closer than cornerSubPix gets


def test_a_corner_whose_window_leaves_the_image_or_sees_no_saddle_keeps_its_estimate() -> None:
    image = np.full((40, 40), 128, np.uint8)
    start = np.array([[1.2, 20.0], [20.0, 20.0]])
    axes = np.tile(np.eye(2) * 6.0, (2, 1, 1))
    assert np.array_equal(refine_saddles(image, start, axes), start)  # outside; flat (no saddle)
    far = np.array([[500.0, -300.0], [-50.0, 20.0]])
    assert np.array_equal(refine_saddles(image, far, axes), far)  # wholly off the image
