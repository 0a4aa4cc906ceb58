"""Checkerboard detection in hard images: which boards are found, how well, how fast (issue 14, item 4).

Rendered 640x480 frames (Kinect RGB intrinsics, f = 525 px) of a 9x6 inner-corner board with 25 or 50 mm
squares, 1-4 m from the camera, turned 0-60 degrees away from it (about its vertical axis, +-10 degrees about
the other two), blurred (Gaussian sigma 0.5-2 px), unevenly lit (a brightness ramp of up to +-40 % across the
image) and noisy (2-4 grey levels). Every frame sees the whole board. Per frame three detectors are scored:

* ``classic``: ``findChessboardCorners`` with ``CALIB_CB_FAST_CHECK`` on the whole frame (the previous code);
* ``sb``: OpenCV's sector-based ``findChessboardCornersSB`` (``CALIB_CB_NORMALIZE_IMAGE``) on the whole frame,
  the strongest stock detector, as the reference of what can be found;
* ``doanet``: :func:`detect_board` cold (no previous frame), and :class:`BoardTracker` on the next frame of
  a camera that moved 1 cm and 0.5 degrees (the agent's steady state: following last frame's corners, then
  searching last frame's region); ``tracking_frames_followed`` is the share of those frames that needed no
  detector.

Board-free frames (``board_free``): grey noise, random blocks, and hard frames of boards of other sizes (10x5,
8x5, 9x8, 7x6, the 9x6 board's nearest competitors); any 9x6 board found there is a false detection.

Error: camera position (m) and rotation angle (deg) of ``T_cam_board`` against the truth, and the corners'
RMS distance (px) from their exact projections. The physical limit beside them: the Cramer-Rao bound of the
camera position and rotation for the cell's true poses when each corner coordinate has independent noise of
``CRLB_SIGMA_PX`` (0.05 px). Time: CPU time on one core (``cv2.setNumThreads(1)``, process pinned); the
machine is shared, so the load average is saved, and the tracked frame's time is also given as a ratio to the
stock classic detector's on the same frames (the ratio moves far less with the load than the times do). The
constants (detectors, saddle windows) were chosen on frames of seed 0 (``--seed 0``, tuning), those of the
model fit (services/pose_agent/board_fit.py) on seeds 0 and 3; the reported runs use seeds 1 and 2
(evaluation). Seed 1's one miss before the model fit existed was looked at (it is why the fit exists, and it
set the fit's lower share of X-junctions), so seed 4 is run too: frames nothing was chosen on.

    .venv/bin/python -m benchmarks.pose_detect                 # evaluation, 12 frames per cell (a few minutes)
    .venv/bin/python -m benchmarks.pose_detect --seed 2        # second evaluation seed
    .venv/bin/python -m benchmarks.pose_detect --seed 4        # third, never looked at
    .venv/bin/python -m benchmarks.pose_detect --seed 0 --frames 4 --out-dir /tmp/tuning

Writes ``benchmarks/results/pose_detect.json`` (seed 1) or ``pose_detect_seed{N}.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from benchmarks.provenance import stamp
from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_tracker import BoardTracker
from doanet.services.pose_agent.camera import kinect_rgb_camera
from doanet.services.pose_agent.checkerboard import FIND_FLAGS, SB_FLAGS, BoardNotFound, detect_board
from doanet.services.pose_agent.render import RenderNoise, render_board

CAMERA = kinect_rgb_camera()
SQUARES_M = (0.025, 0.05)
DISTANCES_M = ((1.0, 2.0), (2.0, 3.0), (3.0, 4.0))
Result = tuple[bool, float, float, float, float]  # found, position error m, rotation error deg, seconds, corner RMS px
#: Corner noise (px, per coordinate) of the Cramer-Rao reference figures.
CRLB_SIGMA_PX = 0.05


def cam_board_pose(board: Board, dist_m: float, tilt_deg: float, rng: np.random.Generator) -> Pose:
    """``T_cam_board``: board centre ``dist_m`` ahead, near the optical axis, turned ``tilt_deg`` about its y."""
    centre = np.array([(board.cols - 1) / 2, (board.rows - 1) / 2, 0.0]) * board.square_m
    angles = [tilt_deg * rng.choice([-1.0, 1.0]), rng.uniform(-10, 10), rng.uniform(-10, 10)]
    rot = Rotation.from_euler("yxz", angles, degrees=True).as_matrix()
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = np.array([rng.uniform(-0.12, 0.12), rng.uniform(-0.08, 0.08), 1.0]) * dist_m - rot @ centre
    return Pose.from_matrix(m)


def nudged(pose: Pose, rng: np.random.Generator) -> Pose:
    """The same pose after the camera moved 1 cm and turned 0.5 degrees (one frame of a moving robot)."""
    m = pose.matrix()
    step = np.eye(4)
    step[:3, :3] = Rotation.from_rotvec(np.deg2rad(0.5) * _unit(rng)).as_matrix()
    step[:3, 3] = 0.01 * _unit(rng)
    return Pose.from_matrix(step @ m)


def _unit(rng: np.random.Generator) -> NDArray[np.float64]:
    v = rng.normal(size=3)
    return np.asarray(v / np.linalg.norm(v), dtype=float)


def in_view(board: Board, pose: Pose) -> bool:
    s = board.square_m
    rim = np.array([[x, y, 0.0] for x in (-2 * s, (board.cols + 1) * s) for y in (-2 * s, (board.rows + 1) * s)])
    pts = pose.transform_points(rim)
    uv = (CAMERA.matrix @ (pts / pts[:, 2:3]).T).T[:, :2]
    return bool(np.all(pts[:, 2] > 0) and np.all((uv > 5) & (uv < np.array(CAMERA.size_px) - 5)))


def errors(rvec: NDArray[np.float64], tvec: NDArray[np.float64], truth: Pose) -> tuple[float, float]:
    """Camera-centre error (m) and rotation-angle error (deg) of an estimated ``T_cam_board``."""
    m = truth.matrix()
    r_est = Rotation.from_rotvec(rvec).as_matrix()
    centre_est, centre_true = -r_est.T @ tvec, -m[:3, :3].T @ m[:3, 3]
    angle = Rotation.from_matrix(r_est.T @ m[:3, :3]).magnitude()
    return float(np.linalg.norm(centre_est - centre_true)), math.degrees(angle)


def timed(fn: Callable[[], object], board: Board, truth: Pose) -> Result:
    """Run a doanet detector (returning a :class:`BoardPose`) and score it against the truth."""
    t0 = time.process_time()
    try:
        out = fn()
    except BoardNotFound:
        out = None
    dt = time.process_time() - t0
    if out is None:
        return False, math.nan, math.nan, dt, math.nan
    det: Any = out
    return (True, *errors(det.rvec, det.tvec, truth), dt, corner_rms(det.corners_px, board, truth))


def true_corners(board: Board, truth: Pose) -> NDArray[np.float64]:
    """The exact projections (N, 2) px of the board's inner corners."""
    m = truth.matrix()
    uv, _ = cv2.projectPoints(board.object_points(), cv2.Rodrigues(m[:3, :3])[0], m[:3, 3], CAMERA.matrix,
                              CAMERA.distortion)
    return np.asarray(uv, dtype=float).reshape(-1, 2)


def corner_rms(corners: NDArray[np.float64], board: Board, truth: Pose) -> float:
    """RMS distance (px) of detected corners from the true ones (either end of the board first)."""
    pts, ref = np.asarray(corners, dtype=float).reshape(-1, 2), true_corners(board, truth)
    return min(float(np.sqrt(np.mean(np.sum((c - ref) ** 2, axis=1)))) for c in (pts, pts[::-1]))


def crlb(board: Board, truth: Pose, sigma_px: float = CRLB_SIGMA_PX) -> tuple[float, float]:
    """Cramer-Rao bound of the camera-centre (m, RMS of the 3-D error) and rotation (deg) of ``T_cam_board``
    when every corner coordinate carries independent noise of ``sigma_px``: cov = sigma² (JᵀJ)⁻¹ of (rvec,
    tvec), propagated to the centre -Rᵀt with a numerical Jacobian."""
    m = truth.matrix()
    x0 = np.concatenate([cv2.Rodrigues(m[:3, :3])[0].reshape(3), m[:3, 3]])
    _, jac = cv2.projectPoints(board.object_points(), x0[:3], x0[3:], CAMERA.matrix, CAMERA.distortion)
    cov = sigma_px ** 2 * np.linalg.inv(jac[:, :6].T @ jac[:, :6])

    def centre(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(-cv2.Rodrigues(x[:3])[0].T @ x[3:], dtype=float)

    g = np.column_stack([(centre(x0 + h) - centre(x0 - h)) / 2e-7 for h in np.eye(6) * 1e-7])
    return float(np.sqrt(np.trace(g @ cov @ g.T))), math.degrees(float(np.sqrt(np.trace(cov[:3, :3]))))


def opencv_only(gray: NDArray[np.uint8], board: Board, sb: bool, truth: Pose) -> Result:
    """A stock OpenCV detector alone on the whole frame, its corners put through solvePnP.

    Stock detectors may start from either end of the board; the ordering nearer the truth is scored.
    """
    t0 = time.process_time()
    if sb:
        found, corners = cv2.findChessboardCornersSB(gray, board.pattern_size, flags=SB_FLAGS)
    else:
        found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=FIND_FLAGS)
    dt = time.process_time() - t0
    if not found:
        return False, math.nan, math.nan, dt, math.nan
    obj = board.object_points()
    scores = []
    for c in (corners, np.ascontiguousarray(corners[::-1])):
        _, rvec, tvec = cv2.solvePnP(obj, c, CAMERA.matrix, CAMERA.distortion, flags=cv2.SOLVEPNP_IPPE)
        scores.append(errors(np.asarray(rvec, dtype=float).reshape(3), np.asarray(tvec, dtype=float).reshape(3),
                             truth))
    pos, rot = min(scores)
    return True, pos, rot, dt, corner_rms(np.asarray(corners, dtype=float), board, truth)


def frame_pair(board: Board, dist: tuple[float, float],
               rng: np.random.Generator) -> tuple[list[Pose], list[NDArray[np.uint8]]]:
    """Two consecutive frames (poses, images) of one hard case, the whole board in view in both."""
    while True:
        first = cam_board_pose(board, rng.uniform(*dist), rng.uniform(0.0, 60.0), rng)
        second = nudged(first, rng)
        if in_view(board, first) and in_view(board, second):
            break
    noise = RenderNoise(blur_px=rng.uniform(0.5, 2.0), noise_gray=rng.uniform(2.0, 4.0),
                        light_gradient=rng.uniform(0.0, 0.4))
    return [first, second], [render_board(board, CAMERA, p, noise, rng) for p in (first, second)]


def run_cell(square_m: float, dist: tuple[float, float], frames: int, seed: int) -> dict[str, object]:
    board = Board(9, 6, square_m)
    rng = np.random.default_rng([seed, round(square_m * 1000), round(dist[0] * 10)])
    rows: dict[str, list[Result]] = {"classic": [], "sb": [], "doanet_cold": [], "doanet_tracking": []}
    bounds, followed = [], 0
    for _ in range(frames):
        (p1, p2), (im1, im2) = frame_pair(board, dist, rng)
        rows["classic"].append(opencv_only(im1, board, False, p1))
        rows["sb"].append(opencv_only(im1, board, True, p1))
        rows["doanet_cold"].append(timed(partial(detect_board, im1, board, CAMERA), board, p1))
        tracker = BoardTracker(board, CAMERA)
        try:
            tracker.detect(im1)
        except BoardNotFound:
            pass
        rows["doanet_tracking"].append(timed(partial(tracker.detect, im2), board, p2))
        followed += tracker.followed
        bounds.append(crlb(board, p1))
    b = np.asarray(bounds)
    return {"square_m": square_m, "distance_m": list(dist), "frames": frames,
            "detectors": {name: summarise(r) for name, r in rows.items()},
            "tracking_frames_followed": followed / frames,
            "crlb_at_sigma_px": CRLB_SIGMA_PX, "crlb_position_median_mm": 1e3 * float(np.median(b[:, 0])),
            "crlb_rotation_median_deg": float(np.median(b[:, 1]))}


def summarise(results: list[Result]) -> dict[str, float]:
    found = [r for r in results if r[0]]
    pos = [r[1] for r in found]
    rot = [r[2] for r in found]
    times = [r[3] for r in results]
    return {"found": len(found) / len(results),
            "position_error_median_mm": 1e3 * float(np.median(pos)) if pos else math.nan,
            "rotation_error_median_deg": float(np.median(rot)) if rot else math.nan,
            "corner_rms_median_px": float(np.median([r[4] for r in found])) if found else math.nan,
            "ms_median": 1e3 * float(np.median(times)), "ms_p95": 1e3 * float(np.percentile(times, 95)),
            "fps_median": 1.0 / float(np.median(times))}


#: Boards of other sizes in the board-free frames: the nearest competitors of a 9x6 board (one row or column
#: more or fewer; each with one odd and one even count, as a usable board has).
WRONG_SIZES = ((10, 5), (8, 5), (9, 8), (7, 6))


def board_free(rng: np.random.Generator, frames_per_size: int = 3) -> dict[str, object]:
    """False detections of the 9x6 board, and doanet's time to say 'no board', on frames without one.

    Grey noise, a cluttered frame of random blocks, and hard frames (as :func:`frame_pair`'s, 25 mm squares at
    1.5-3 m) of boards of :data:`WRONG_SIZES`, which share the 9x6 board's squares and rim.
    """
    board = Board(9, 6, 0.05)
    noise = np.clip(rng.normal(128, 20, (480, 640)), 0, 255).astype(np.uint8)
    clutter = cv2.GaussianBlur(rng.integers(0, 255, (48, 64)).astype(np.uint8), (0, 0), 0.7)
    clutter = cv2.resize(clutter, (640, 480), interpolation=cv2.INTER_NEAREST)
    out: dict[str, object] = {}
    false = 0
    for name, image in (("noise", noise), ("blocks", np.asarray(clutter, dtype=np.uint8))):
        runs = [timed(partial(detect_board, image, board, CAMERA), board, Pose.from_matrix(np.eye(4)))
                for _ in range(10)]
        out[f"{name}_ms"] = 1e3 * float(np.median([r[3] for r in runs]))
        false += int(runs[0][0])
    target, runs = Board(9, 6, 0.025), []
    for cols, rows in WRONG_SIZES:
        other = Board(cols, rows, 0.025)
        for _ in range(frames_per_size):
            (p1, _), (image, _) = frame_pair(other, (1.5, 3.0), rng)
            runs.append(timed(partial(detect_board, image, target, CAMERA), target, p1))
    out["wrong_size_boards"] = {"sizes": [list(s) for s in WRONG_SIZES], "frames": len(runs),
                                "false_detections": sum(int(r[0]) for r in runs),
                                "ms_median": 1e3 * float(np.median([r[3] for r in runs]))}
    out["false_detections"] = false + sum(int(r[0]) for r in runs)
    out["frames"] = 2 + len(runs)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=12, help="frames per (square, distance) cell")
    parser.add_argument("--seed", type=int, default=1, help="1, 2 and 4: evaluation (0 and 3: tuning)")
    parser.add_argument("--core", type=int, default=0, help="pin to this core (-1: no pinning)")
    parser.add_argument("--out-dir", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args()
    if args.core >= 0:
        os.sched_setaffinity(0, {args.core})
    cv2.setNumThreads(1)
    load_before = os.getloadavg()[0]
    cells = []
    for square in SQUARES_M:
        for dist in DISTANCES_M:
            cell = run_cell(square, dist, args.frames, args.seed)
            cells.append(cell)
            line = "  ".join(f"{k} {v['found']:.0%} {v['position_error_median_mm']:.1f} mm "
                             f"{v['rotation_error_median_deg']:.2f} deg {v['ms_median']:.0f} ms"
                             for k, v in cell["detectors"].items())  # type: ignore[attr-defined]
            print(f"{square * 1000:.0f} mm squares, {dist[0]:.0f}-{dist[1]:.0f} m: {line}", flush=True)
    result = {"setup": {"seed": args.seed, "frames_per_cell": args.frames, "image_px": list(CAMERA.size_px),
                        "board_inner_corners": [9, 6], "tilt_deg": [0, 60], "blur_px": [0.5, 2.0],
                        "light_gradient": [0.0, 0.4], "noise_gray": [2.0, 4.0], "cpus": sorted(os.sched_getaffinity(0)),
                        "load_average_1min": {"before": load_before, "after": os.getloadavg()[0]}},
              "cells": cells}
    free = board_free(np.random.default_rng([args.seed, 7]))
    result["board_free"] = free
    result["targets"] = {**targets(cells), "board_free_false_detections": free["false_detections"]}
    print(json.dumps(result["targets"], indent=1))
    args.out_dir.mkdir(parents=True, exist_ok=True)
    name = "pose_detect.json" if args.seed == 1 else f"pose_detect_seed{args.seed}.json"
    (args.out_dir / name).write_text(json.dumps(stamp(result), indent=1) + "\n")


def targets(cells: list[dict]) -> dict[str, object]:
    """Every board up to 3 m found; median errors within 1 cm and 0.3 deg; >= 30 fps (tracking, one core)."""
    near = [c["detectors"]["doanet_tracking"] for c in cells if c["distance_m"][1] <= 3.0]
    cold = [c["detectors"]["doanet_cold"] for c in cells if c["distance_m"][1] <= 3.0]
    pos = max(d["position_error_median_mm"] for d in near)
    rot = max(d["rotation_error_median_deg"] for d in near)
    fps = min(d["fps_median"] for d in near)
    return {"found_up_to_3m_tracking": min(d["found"] for d in near),
            "found_up_to_3m_cold": min(d["found"] for d in cold),
            "all_found_up_to_3m": min(d["found"] for d in near + cold) == 1.0,
            "worst_cell_position_error_median_mm": pos, "position_within_10mm": pos <= 10.0,
            "worst_cell_rotation_error_median_deg": rot, "rotation_within_0.3deg": rot <= 0.3,
            "worst_cell_fps_tracking": fps, "fps_ge_30": fps >= 30.0,
            "worst_cell_fps_cold": min(d["fps_median"] for d in cold),
            # load-independent: a tracked frame's CPU time over the stock classic detector's on the same frames
            "worst_cell_tracking_over_classic_ms": max(c["detectors"]["doanet_tracking"]["ms_median"]
                                                       / c["detectors"]["classic"]["ms_median"]
                                                       for c in cells if c["distance_m"][1] <= 3.0),
            "worst_cell_crlb_position_mm": max(c["crlb_position_median_mm"] for c in cells
                                               if c["distance_m"][1] <= 3.0)}


if __name__ == "__main__":
    main()
