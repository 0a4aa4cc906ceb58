"""Checkerboard pose speed and accuracy on simulated 640x480 frames (targets of issue 5).

Renders the 9x6 board (0.1 m squares) from random Kinect poses 1-3 m away that see the whole board, then
times ``detect_board`` (findChessboardCorners + saddle refinement + solvePnP + covariance, cold: no previous
frame) and the agent's :class:`BoardTracker` on the next frame of a camera that moved 1 cm and 0.5 degrees,
each on one core (CPU time of the pinned process, ``cv2.setNumThreads(1)``: wall clock on a shared machine
measures the other users too; the load average is saved), and also frames without a
board. Prints and saves benchmarks/results/pose_speed.json.

    OMP_NUM_THREADS=1 python benchmarks/pose_speed.py [--frames 200]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from benchmarks.pose_detect import nudged  # noqa: E402
from benchmarks.provenance import stamp  # noqa: E402
from doanet.common.geometry import Pose, wrap_angle  # noqa: E402
from doanet.services.pose_agent.board_tracker import BoardTracker  # noqa: E402
from doanet.services.pose_agent.chain import board_chain  # noqa: E402
from doanet.services.pose_agent.checkerboard import detect_board  # noqa: E402
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB  # noqa: E402
from doanet.services.pose_agent.render import RenderNoise, render_board  # noqa: E402
from tests.pose.helpers import BOARD, CAMERA, T_WORLD_BOARD, camera_of, random_visible_sensor_poses  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--core", type=int, default=0, help="pin to this core (-1: no pinning)")
    args = parser.parse_args()
    if args.core >= 0:
        os.sched_setaffinity(0, {args.core})
    cv2.setNumThreads(1)
    rng = np.random.default_rng(args.seed)
    truths = random_visible_sensor_poses(args.frames, args.seed)
    images = [render_board(BOARD, CAMERA, camera_of(t).inverse().compose(T_WORLD_BOARD), RenderNoise(), rng)
              for t in truths]
    times, pos_err, yaw_err, sigma = [], [], [], []
    for truth, image in zip(truths, images, strict=True):
        start = time.process_time()
        det = detect_board(image, BOARD, CAMERA)
        [m] = board_chain(0, det.rvec, det.tvec, det.covariance, T_WORLD_BOARD, {"k": HARK_TO_RGB})
        times.append(time.process_time() - start)
        pos_err.append(math.dist(m.pose.position_m, truth.position_m))
        yaw_err.append(abs(math.degrees(float(wrap_angle(m.pose.yaw_rad - truth.yaw_rad)))))
        sigma.append(m.position_sigma_m)
    tracked, followed = _tracking_times(truths, images, args.seed)
    blank = np.clip(rng.normal(128, 20, (480, 640)), 0, 255).astype(np.uint8)
    empty = []
    for _ in range(50):
        start = time.process_time()
        try:
            detect_board(blank, BOARD, CAMERA)
        except Exception:  # the expected BoardNotFound
            pass
        empty.append(time.process_time() - start)
    result = {
        "frames": args.frames, "image_px": list(CAMERA.size_px), "board": "9x6 x 0.1 m", "distance_m": [1.0, 3.0],
        "fps_one_core_median": round(1.0 / float(np.median(times)), 1),
        "fps_one_core_mean": round(len(times) / float(np.sum(times)), 1),
        "ms_p95": round(1e3 * float(np.percentile(times, 95)), 2),
        "fps_tracking_median": round(1.0 / float(np.median(tracked)), 1),
        "tracking_ms_p95": round(1e3 * float(np.percentile(tracked, 95)), 2),
        "tracking_frames_followed": round(followed / len(truths), 3),
        "load_average_1min": os.getloadavg()[0],
        "fps_no_board": round(1.0 / float(np.median(empty)), 1),
        "position_error_median_mm": round(1e3 * float(np.median(pos_err)), 3),
        "position_error_p95_mm": round(1e3 * float(np.percentile(pos_err, 95)), 3),
        "yaw_error_median_deg": round(float(np.median(yaw_err)), 4),
        "yaw_error_p95_deg": round(float(np.percentile(yaw_err, 95)), 4),
        "position_sigma_median_mm": round(1e3 * float(np.median(sigma)), 3),
        "targets": {"position_error_median_mm": 10.0, "yaw_error_median_deg": 0.3, "fps_one_core": 30.0},
    }
    print(json.dumps(result, indent=2))
    out = ROOT / "benchmarks" / "results" / "pose_speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(stamp(result), indent=2) + "\n")
    return 0


def _tracking_times(truths: list[Pose], images: list[NDArray[np.uint8]], seed: int) -> tuple[list[float], int]:
    """Seconds per tracked frame (the frame after each of ``images``) and how many needed no detector."""
    rng = np.random.default_rng([seed, 1])
    times, followed = [], 0
    for truth, image in zip(truths, images, strict=True):
        second = nudged(camera_of(truth).inverse().compose(T_WORLD_BOARD), rng)
        after = render_board(BOARD, CAMERA, second, RenderNoise(), rng)
        tracker = BoardTracker(BOARD, CAMERA)
        tracker.detect(image)
        start = time.process_time()
        tracker.detect(after)
        times.append(time.process_time() - start)
        followed += tracker.followed
    return times, followed


if __name__ == "__main__":
    sys.exit(main())
