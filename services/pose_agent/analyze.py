"""``doanet pose analyze IMAGE --board COLSxROWS --square-m S --camera CAMERA.yaml``: one image, one pose.

Prints JSON: the camera pose in the board frame (``T_board_camera``: K_RGB w.r.t. CB_RGB, thesis 6.2), in
the world (``board_pose``) and, through ``extrinsic``, the DOA sensor's; the reprojection RMS and the
sigmas. With no board in view it prints ``{"found": false, "reason": ...}`` and exits 1; an image or camera
file that cannot be used is a clear message on stderr and exit 2.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board, parse_board_pose, parse_board_size
from doanet.services.pose_agent.camera import CameraFileError, load_camera
from doanet.services.pose_agent.chain import board_chain
from doanet.services.pose_agent.checkerboard import BoardNotFound, detect_board
from doanet.services.pose_agent.config import PoseAnalyzeConfig
from doanet.services.pose_agent.extrinsics import parse_extrinsic
from doanet.services.pose_agent.frames import FrameError, read_image


def analyze(cfg: PoseAnalyzeConfig) -> dict[str, Any]:
    """The JSON-ready result for one image (``found`` false with a ``reason`` when there is no board)."""
    board = Board(*parse_board_size(cfg.board), cfg.square_m)
    camera = load_camera(cfg.camera)
    image = read_image(cfg.image)
    start = time.perf_counter()
    try:
        detection = detect_board(image, board, camera)
    except BoardNotFound as exc:
        return {"image": cfg.image, "found": False, "reason": exc.reason}
    elapsed_ms = (time.perf_counter() - start) * 1e3
    T_world_board = parse_board_pose(cfg.board_pose)
    T_board_cam = detection.T_cam_board.inverse()
    [sensor] = board_chain(0, detection.rvec, detection.tvec, detection.covariance, T_world_board,
                           {"sensor": parse_extrinsic(cfg.extrinsic)})
    return {
        "image": cfg.image, "found": True, "board": cfg.board, "square_m": cfg.square_m,
        "corners": len(detection.corners_px), "reprojection_rms_px": round(detection.rms_px, 4),
        "T_board_camera": _pose(T_board_cam), "T_world_camera": _pose(T_world_board.compose(T_board_cam)),
        "T_world_sensor": {**_pose(sensor.pose), "yaw_deg": round(math.degrees(sensor.pose.yaw_rad), 4)},
        "distance_m": round(math.dist(T_board_cam.position_m, (0, 0, 0)), 4),
        "sensor_position_sigma_m": sensor.position_sigma_m, "sensor_yaw_sigma_deg": math.degrees(sensor.yaw_sigma_rad),
        "rvec": detection.rvec.tolist(), "tvec_m": detection.tvec.tolist(), "detect_ms": round(elapsed_ms, 2),
    }


def _pose(p: Pose) -> dict[str, Any]:
    return {"position_m": [round(x, 6) for x in p.position_m],
            "orientation_xyzw": [round(x, 8) for x in p.orientation_xyzw]}


def main(cfg: PoseAnalyzeConfig) -> int:
    try:
        result = analyze(cfg)
    except (CameraFileError, FrameError) as exc:
        print(f"doanet pose analyze: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0 if result["found"] else 1

