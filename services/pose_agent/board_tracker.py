"""Checkerboard detection over a stream of frames: follow last frame's corners, search its region, then all.

Between two frames of a moving robot the board shifts by a few pixels and barely changes shape, so the
cheapest detector is none at all: the shift of the board's region is measured by phase correlation against
the previous frame's, the previous corners are moved by it and refined on the new image by the saddle fit of
:mod:`~services.pose_agent.corners`, and the result is kept only if it passes checks a wrong grid fails:

* every corner converged to a saddle point;
* the saddles' twists alternate as the squares' colours do, in the reference corner's sense (a grid one
  square off, or started from the wrong end, has them all flipped);
* one step beyond the grid on every side there is no saddle (the white rim): a grid that slid inwards by
  whole squares would find one there;
* the corners form a plane grid (homography residual below :data:`MAX_GRID_RMS_PX`).

Otherwise the detectors search last frame's region (:func:`~services.pose_agent.checkerboard.find_corners`
with a hint; first with the model fit if that is what found the board last frame), then the whole frame.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.services.pose_agent import corners as saddle
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_region import Region, region_around
from doanet.services.pose_agent.camera import CameraModel
from doanet.services.pose_agent.checkerboard import (
    BoardNotFound,
    BoardPose,
    checked_gray,
    locate_corners,
    pose_from_corners,
)

FloatArray = NDArray[np.float64]
#: Largest homography residual (px RMS) of followed corners: a real grid leaves 0.05-0.3 px (perspective and
#: lens distortion the homography lacks).
MAX_GRID_RMS_PX = 0.5
#: Points one step beyond the grid (on the rim) must be less point-symmetric than this, and than every corner.
MIN_RIM_ASYMMETRY = 0.4


class BoardTracker:
    """Board poses from consecutive frames, following the last frame's corners first (see the module).

    ``followed`` counts frames whose corners were followed, ``searched`` those a detector had to find.
    The memory of the last frame is forgotten as soon as the board is not found, so a lost board is searched
    for on the whole frame in the same call.
    """

    def __init__(self, board: Board, camera: CameraModel) -> None:
        self.board = board
        self.camera = camera
        self.region: Region | None = None
        self._corners: FloatArray | None = None
        self._patch: NDArray[np.float32] | None = None
        self.followed = 0
        self.searched = 0

    def detect(self, image: NDArray[np.uint8]) -> BoardPose:
        """The board's pose in ``image``; raises :class:`BoardNotFound` (and forgets the board) if absent."""
        try:
            gray = checked_gray(image, self.camera)
            corners, fitted = self._follow(gray), False
            if corners is None:
                corners, fitted = locate_corners(gray, self.board, self.region)
                self.searched += 1
            else:
                self.followed += 1
            pose = pose_from_corners(corners, self.board, self.camera)
        except BoardNotFound:
            self.region, self._corners, self._patch = None, None, None
            raise
        self._remember(gray, pose.corners_px, fitted)
        return pose

    def _remember(self, gray: NDArray[np.uint8], corners_px: FloatArray, fitted: bool) -> None:
        self._corners = corners_px.copy()
        region = board_region(corners_px.astype(np.float32), self.board, self.camera.size_px)
        self.region = replace(region, fitted=fitted)
        r = self.region
        self._patch = gray[r.y0:r.y1, r.x0:r.x1].astype(np.float32)

    def _follow(self, gray: NDArray[np.uint8]) -> NDArray[np.float32] | None:
        """Last frame's corners moved with the board and refined, or None if any check fails."""
        if self._corners is None or self._patch is None or self.region is None:
            return None
        r = self.region
        if min(self._patch.shape) < 16:
            return None
        window = cv2.createHanningWindow((self._patch.shape[1], self._patch.shape[0]), cv2.CV_32F)
        (dx, dy), _ = cv2.phaseCorrelate(self._patch, gray[r.y0:r.y1, r.x0:r.x1].astype(np.float32), window)
        moved = self._corners + np.array([dx, dy])
        axes = saddle.grid_axes(moved, self.board.rows, self.board.cols)
        fit = saddle.fit_saddles(gray, moved, axes)
        if not (np.all(fit.converged) and _twists_match(fit.twist, self.board)):
            return None
        if not (_rim_is_plain(gray, fit.corners_px, self.board) and _grid_rms(fit.corners_px, self.board)
                <= MAX_GRID_RMS_PX):
            return None
        return np.ascontiguousarray(fit.corners_px.reshape(-1, 1, 2), dtype=np.float32)


def board_region(corners: NDArray[np.float32], board: Board, size_px: tuple[int, int]) -> Region:
    """The region to search next frame for a board whose corners were ``corners`` (N, 1, 2)."""
    grid = corners.reshape(board.rows, board.cols, 2).astype(float)
    along = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))
    across = float(np.median(np.linalg.norm(np.diff(grid, axis=0), axis=2)))
    # the geometric mean: a tilted board's short spacing alone would enlarge the crop more than it needs
    lattice = np.array([np.median(np.diff(grid, axis=1).reshape(-1, 2), axis=0),
                        np.median(np.diff(grid, axis=0).reshape(-1, 2), axis=0)])
    if np.linalg.det(lattice) < 0:
        lattice[1] = -lattice[1]
    return region_around(grid.reshape(-1, 2), math.sqrt(along * across), size_px, 2.5, lattice)


def _parity(board: Board) -> NDArray[np.int64]:
    """+1 where the corner's (column + row) is even, else -1, in OpenCV's row order (N,)."""
    i, j = np.meshgrid(np.arange(board.cols), np.arange(board.rows))
    return np.where((i + j).ravel() % 2 == 0, 1, -1)


def _twists_match(twist: NDArray[np.int64], board: Board) -> bool:
    """Whether the saddles twist as a board read from its reference corner does.

    At the reference corner the square towards (+column, +row) is black (dark) and its neighbours light,
    so the αβ term of the fit is negative there and alternates along rows and columns.
    """
    return bool(np.all(twist * _parity(board) == -1))


def _rim_is_plain(gray: NDArray[np.uint8], corners_px: FloatArray, board: Board) -> bool:
    """Whether no point one grid step beyond the corner grid is a corner (point-symmetric) as its corners are."""
    grid = corners_px.reshape(board.rows, board.cols, 2)
    ring = np.concatenate([2 * grid[0] - grid[1], 2 * grid[-1] - grid[-2],
                           2 * grid[:, 0] - grid[:, 1], 2 * grid[:, -1] - grid[:, -2]])
    inner_axes = saddle.grid_axes(corners_px, board.rows, board.cols)
    ring_axes = np.tile(np.median(inner_axes, axis=0), (len(ring), 1, 1))
    inner = saddle.asymmetry(gray, corners_px, inner_axes)
    outer = saddle.asymmetry(gray, ring, ring_axes)
    return bool(np.min(outer) > max(MIN_RIM_ASYMMETRY, float(np.max(inner))))


def _grid_rms(corners_px: FloatArray, board: Board) -> float:
    """RMS (px) of the corners about the homography that best maps the board's grid onto them."""
    obj = board.object_points()[:, :2].astype(np.float32)
    pts = corners_px.reshape(-1, 2).astype(np.float32)
    homography, _ = cv2.findHomography(obj, pts)
    if homography is None:
        return math.inf
    mapped = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), homography).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((mapped - pts) ** 2, axis=1))))
