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

#: Fill resolution (fine pixels per image pixel, each way) of the board's bounding box. The fill places an
#: edge to one fine pixel, so the rendered corners are off their true projection by up to half of one: 0.05-0.065
#: px RMS at 4 (the corner error every detector then showed, whatever its method), 0.015-0.017 px at 16.
SUPERSAMPLE = 16
#: The fine canvas is kept below this many pixels (a board filling the frame is filled at a lower resolution).
MAX_FINE_PIXELS = 8_000_000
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
    outlines = _board_outlines(board)
    uv, usable = _project(camera, T_cam_board, outlines)
    x0, y0, x1, y1 = _bounding_box(uv[0], camera.size_px) if usable[0] else (0, 0, width, height)
    ss = int(np.clip(np.sqrt(MAX_FINE_PIXELS / max((x1 - x0) * (y1 - y0), 1)), 1, SUPERSAMPLE))
    canvas = np.full(((y1 - y0) * ss, (x1 - x0) * ss), BACKGROUND, dtype=np.uint8)
    # pixel centres sit at integer coordinates at both resolutions: full-res u is fine-res (u + 0.5) S - 0.5
    fine = (uv - np.array([x0, y0]) + 0.5) * ss - 0.5
    shift = 4
    polys = [np.rint(f * (1 << shift)).astype(np.int32).reshape(-1, 1, 2) for f in fine]
    if usable[0]:
        cv2.fillPoly(canvas, [polys[0]], color=WHITE, lineType=cv2.LINE_8, shift=shift)
    black = [poly for poly, ok in zip(polys[1:], usable[1:], strict=True) if ok]
    if black:  # the squares only touch at corners, so one call fills them all
        cv2.fillPoly(canvas, black, color=BLACK, lineType=cv2.LINE_8, shift=shift)
    image = np.full((height, width), BACKGROUND, dtype=np.float32)
    image[y0:y1, x0:x1] = cv2.resize(canvas, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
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


def _board_outlines(board: Board) -> NDArray[np.float64]:
    """Polygons (P, 4 EDGE_STEPS, 2) in the board plane (m): the white rim, then every black square."""
    s = board.square_m
    lo, hi_x, hi_y = -2 * s, (board.cols + 1) * s, (board.rows + 1) * s  # one square of white rim
    squares = [[(lo, lo), (hi_x, lo), (hi_x, hi_y), (lo, hi_y)]]
    for a in range(board.cols + 1):
        for b in range(board.rows + 1):
            if board.is_black(a, b):
                xa, yb = (a - 1) * s, (b - 1) * s
                squares.append([(xa, yb), (xa + s, yb), (xa + s, yb + s), (xa, yb + s)])
    corners = np.asarray(squares, dtype=float)  # (P, 4, 2)
    u = np.arange(EDGE_STEPS) / EDGE_STEPS
    nxt = np.roll(corners, -1, axis=1)
    edges = corners[:, :, None, :] + u[None, None, :, None] * (nxt - corners)[:, :, None, :]
    return edges.reshape(len(squares), -1, 2)


def _project(camera: CameraModel, T_cam_board: Pose,
             outlines: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Image points (P, V, 2) px of the outlines and whether each polygon can be drawn: one crossing the
    camera plane is not (a real camera would not see it whole either), nor one projecting absurdly far."""
    n_poly, n_vert = outlines.shape[:2]
    pts = np.column_stack([outlines.reshape(-1, 2), np.zeros(n_poly * n_vert)])
    m = T_cam_board.matrix()
    z = (pts @ m[2, :3] + m[2, 3]).reshape(n_poly, n_vert)
    img, _ = cv2.projectPoints(pts, cv2.Rodrigues(m[:3, :3])[0], m[:3, 3], camera.matrix, camera.distortion)
    uv = np.asarray(img, dtype=float).reshape(n_poly, n_vert, 2)
    usable = np.all(z > 1e-3, axis=1) & np.all(np.isfinite(uv), axis=(1, 2)) & (np.abs(uv).max(axis=(1, 2)) < 1e5)
    return np.where(usable[:, None, None], uv, 0.0), usable


def _bounding_box(uv: NDArray[np.float64], size_px: tuple[int, int]) -> tuple[int, int, int, int]:
    """Image pixels ``[x0, x1) x [y0, y1)`` holding the points ``uv`` (V, 2), grown 2 px, clipped."""
    width, height = size_px
    lo, hi = np.floor(uv.min(axis=0)) - 2, np.ceil(uv.max(axis=0)) + 3
    x0, y0 = int(np.clip(lo[0], 0, width - 1)), int(np.clip(lo[1], 0, height - 1))
    x1, y1 = int(np.clip(hi[0], x0 + 1, width)), int(np.clip(hi[1], y0 + 1, height))
    return x0, y0, x1, y1
