"""A lens that bends straight lines: the pose is recovered with its calibration, and it matters."""

from __future__ import annotations

import math

import numpy as np

from doanet.common.geometry import Pose, wrap_angle
from doanet.services.pose_agent.camera import CameraModel
from doanet.services.pose_agent.chain import board_chain
from doanet.services.pose_agent.checkerboard import detect_board
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB
from doanet.services.pose_agent.render import RenderNoise, render_board
from tests.pose.helpers import BOARD, CAMERA, T_WORLD_BOARD, camera_of, random_visible_sensor_poses

# A wide-angle webcam's barrel distortion (OpenCV k1 k2 p1 p2 k3): image corners move by about 60 px.
DISTORTED = CameraModel(CAMERA.matrix, np.array([-0.28, 0.12, 0.0008, -0.0005, -0.02]), CAMERA.size_px)


def _errors(truth: Pose, seen_by: CameraModel, seed: int) -> tuple[float, float]:
    image = render_board(BOARD, DISTORTED, camera_of(truth).inverse().compose(T_WORLD_BOARD), RenderNoise(),
                         np.random.default_rng(seed))
    detection = detect_board(image, BOARD, seen_by)
    [m] = board_chain(0, detection.rvec, detection.tvec, detection.covariance, T_WORLD_BOARD, {"k": HARK_TO_RGB})
    return math.dist(m.pose.position_m, truth.position_m), math.degrees(abs(wrap_angle(m.pose.yaw_rad - truth.yaw_rad)))


def test_a_distorted_lens_with_its_calibration_gives_the_targets_and_without_it_does_not() -> None:
    poses = random_visible_sensor_poses(10, seed=8)
    calibrated = np.array([_errors(p, DISTORTED, k) for k, p in enumerate(poses)])
    pinhole = np.array([_errors(p, CAMERA, k) for k, p in enumerate(poses)])
    assert np.median(calibrated[:, 0]) <= 0.01 and np.median(calibrated[:, 1]) <= 0.3, calibrated
    assert np.median(pinhole[:, 0]) > 3 * np.median(calibrated[:, 0]), (pinhole, calibrated)  # ~60 vs ~3 mm
