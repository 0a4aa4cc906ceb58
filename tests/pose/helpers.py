"""Shared builders for the pose tests: a board, a camera, and camera poses that look at the board."""

from __future__ import annotations

import math

import numpy as np

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board, upright_board_pose
from doanet.services.pose_agent.camera import kinect_rgb_camera
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB

BOARD = Board(9, 6, 0.1)
CAMERA = kinect_rgb_camera()
T_WORLD_BOARD = upright_board_pose(0.0, 0.0, 1.5, -90.0)
BOARD_CENTRE = np.array([0.4, 0.25, 0.0])


def sensor_facing_board(distance_m: float, around_deg: float, azimuth_deg: float, dz_m: float = 0.0) -> Pose:
    """True ``T_world_sensor`` of a level Kinect ``distance_m`` from the board centre, ``around_deg`` off its
    normal, with the board centre at ``azimuth_deg`` in the sensor frame."""
    centre = T_WORLD_BOARD.transform_points(BOARD_CENTRE)
    ang = math.radians(-90.0 + around_deg)
    x, y = centre[0] + distance_m * math.cos(ang), centre[1] + distance_m * math.sin(ang)
    yaw = math.atan2(centre[1] - y, centre[0] - x) - math.radians(azimuth_deg)
    return Pose.from_xy_yaw(x, y, yaw, centre[2] + dz_m)


def camera_of(T_world_sensor: Pose, roll_deg: float = 0.0) -> Pose:
    """``T_world_cam`` of the Kinect RGB camera (appendix A.6.1), optionally rolled about its optical axis."""
    roll = Pose.from_matrix(_rot_z(math.radians(roll_deg)))
    return T_world_sensor.compose(HARK_TO_RGB.inverse()).compose(roll)


def _rot_z(angle: float) -> np.ndarray:
    m = np.eye(4)
    m[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    return m


def board_fully_in_view(T_world_cam: Pose, margin_px: float = 5.0) -> bool:
    """Whether the whole board, white rim included, projects inside the image."""
    s = BOARD.square_m
    xs, ys = (-2 * s, (BOARD.cols + 1) * s), (-2 * s, (BOARD.rows + 1) * s)
    corners = np.array([[x, y, 0.0] for x in xs for y in ys])
    pts = T_world_cam.inverse().compose(T_WORLD_BOARD).transform_points(corners)
    if np.any(pts[:, 2] <= 0):
        return False
    uv = (CAMERA.matrix @ (pts / pts[:, 2:3]).T).T[:, :2]
    w, h = CAMERA.size_px
    return bool(np.all((uv > margin_px) & (uv < np.array([w, h]) - margin_px)))


def random_visible_sensor_poses(n: int, seed: int, distance_m: tuple[float, float] = (1.0, 3.0)) -> list[Pose]:
    """``n`` level Kinect poses 1-3 m from the board whose camera sees the whole board."""
    rng = np.random.default_rng(seed)
    out: list[Pose] = []
    while len(out) < n:
        pose = sensor_facing_board(rng.uniform(*distance_m), rng.uniform(-45, 45), rng.uniform(-15, 15),
                                   rng.uniform(-0.3, 0.1))
        if board_fully_in_view(camera_of(pose)):
            out.append(pose)
    return out
