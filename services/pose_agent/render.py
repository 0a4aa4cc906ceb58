"""Synthetic camera images of a checkerboard, for simulation and tests.

The board's squares are projected with ``cv2.projectPoints`` from the camera's true pose and intrinsics
(distortion included: square edges are subdivided so they bend as a real lens bends them), filled at
``SUPERSAMPLE`` times the resolution and area-averaged down (anti-aliasing without a bias towards either
colour), lit unevenly (a brightness ramp of +-``light_gradient`` across the image in a random direction, as a
lamp to one side gives), blurred by a Gaussian of ``blur_px`` and corrupted by Gaussian pixel noise of
``noise_gray`` grey levels. The detector then reads these images with exactly the code it uses on a real camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.camera import CameraModel

SUPERSAMPLE = 4
EDGE_STEPS = 4
BACKGROUND, WHITE, BLACK = 110.0, 225.0, 30.0


@dataclass(frozen=True)
class RenderNoise:
    """Image degradations: Gaussian blur sigma (px), additive pixel noise sigma (grey levels, 0..255) and the
    relative amplitude of an uneven-light brightness ramp (0: even light; 0.5: from 0.5x to 1.5x)."""

    blur_px: float = 0.8
    noise_gray: float = 2.0
    light_gradient: float = 0.0


def render_board(board: Board, camera: CameraModel, T_cam_board: Pose, noise: RenderNoise,
                 rng: np.random.Generator) -> NDArray[np.uint8]:
    """A grey ``uint8`` image (height, width) of ``board`` seen by ``camera``.

    ``T_cam_board`` maps board-frame points into the camera's optical frame. Parts of the board behind the
    camera are not drawn (a board the camera cannot see gives an image without it).
    """
    width, height = camera.size_px
    canvas = np.full((height * SUPERSAMPLE, width * SUPERSAMPLE), BACKGROUND, dtype=np.uint8)
    s = board.square_m
    margin = s  # the white rim around the outer squares, which the detector needs
    lo, hi_x, hi_y = -s - margin, board.cols * s + margin, board.rows * s + margin
    _fill(canvas, camera, T_cam_board, [(lo, lo), (hi_x, lo), (hi_x, hi_y), (lo, hi_y)], WHITE)
    for a in range(board.cols + 1):
        for b in range(board.rows + 1):
            if board.is_black(a, b):
                x0, y0 = (a - 1) * s, (b - 1) * s
                _fill(canvas, camera, T_cam_board, [(x0, y0), (x0 + s, y0), (x0 + s, y0 + s), (x0, y0 + s)], BLACK)
    image = np.asarray(cv2.resize(canvas, (width, height), interpolation=cv2.INTER_AREA), dtype=np.float32)
    if noise.light_gradient > 0:
        image *= _light_ramp(width, height, noise.light_gradient, rng)
    if noise.blur_px > 0:
        image = np.asarray(cv2.GaussianBlur(image, (0, 0), noise.blur_px), dtype=np.float32)
    if noise.noise_gray > 0:
        image += rng.normal(0.0, noise.noise_gray, image.shape).astype(np.float32)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def _light_ramp(width: int, height: int, amplitude: float, rng: np.random.Generator) -> NDArray[np.float32]:
    """Gain (height, width) from 1 - amplitude to 1 + amplitude along a random image direction."""
    angle = rng.uniform(-np.pi, np.pi)
    u, v = np.meshgrid(np.linspace(-1, 1, width), np.linspace(-1, 1, height) * height / width)
    ramp = u * np.cos(angle) + v * np.sin(angle)
    return (1.0 + amplitude * ramp / np.abs(ramp).max()).astype(np.float32)


def _fill(canvas: NDArray[np.uint8], camera: CameraModel, T_cam_board: Pose,
          corners_xy: list[tuple[float, float]], value: float) -> None:
    """Fill the board-plane polygon ``corners_xy`` (metres) on the supersampled canvas."""
    outline = _subdivide(np.asarray(corners_xy, dtype=float))
    board_pts = np.column_stack([outline, np.zeros(len(outline))])
    if np.any(T_cam_board.transform_points(board_pts)[:, 2] <= 1e-3):
        return  # crosses the camera plane: a real camera would not see it whole either
    m = T_cam_board.matrix()
    rvec, _ = cv2.Rodrigues(m[:3, :3])
    img, _ = cv2.projectPoints(board_pts, rvec, m[:3, 3], camera.matrix, camera.distortion)
    # pixel centres sit at integer coordinates at both resolutions: full-res u is fine-res (u + 0.5) S - 0.5
    fine = (img.reshape(-1, 2) + 0.5) * SUPERSAMPLE - 0.5
    if not np.all(np.isfinite(fine)) or np.abs(fine).max() > 1e6:
        return
    shift = 4
    poly = np.rint(fine * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillPoly(canvas, [poly], color=float(value), lineType=cv2.LINE_8, shift=shift)


def _subdivide(polygon: NDArray[np.float64]) -> NDArray[np.float64]:
    """Insert ``EDGE_STEPS - 1`` points on every edge so a distorting lens can bend it."""
    out = []
    for k in range(len(polygon)):
        a, b = polygon[k], polygon[(k + 1) % len(polygon)]
        for u in np.arange(EDGE_STEPS) / EDGE_STEPS:
            out.append(a + u * (b - a))
    return np.asarray(out)
