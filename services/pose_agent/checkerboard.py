"""Camera pose from one image of a checkerboard: find corners, refine them, solve the PnP problem.

Corners are searched, cheapest first: where the previous frame's corners moved to, and then in the region of
the previous frame's board, when tracking (:class:`~services.pose_agent.board_tracker.BoardTracker`); on
the whole frame with ``findChessboardCorners`` and ``CALIB_CB_FAST_CHECK`` (a large board in about 10 ms, a
frame without one rejected in a few); then in the clusters of X-junctions of
:func:`~services.pose_agent.board_region.board_candidates`, each cropped and enlarged so squares are ~16 px
wide, with the classic detector and then the sector-based ``findChessboardCornersSB`` (which finds small,
tilted and blurred boards the classic one misses). Then the saddle-point refinement of
:mod:`~services.pose_agent.corners` on the original image -> the reference-corner check of
``services.pose_agent.board`` -> ``solvePnP`` (IPPE for the planar start, then Levenberg-Marquardt).
The covariance of the pose comes from the reprojection residual: with r the 2N residuals and J their
Jacobian with respect to (rvec, tvec), ``cov = s² (JᵀJ)⁻¹`` with ``s² = |r|² / (2N - 6)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import Pose
from doanet.services.pose_agent import corners as saddle
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_fit import fit_board
from doanet.services.pose_agent.board_region import FIT_MIN_SHARE, MIN_SHARE, Region, board_candidates
from doanet.services.pose_agent.camera import CameraModel

FloatArray = NDArray[np.float64]
FIND_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
CROP_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.005)
#: Boards with a smaller corner spacing (px) give no pose: sub-pixel refinement has nothing left to work on.
MIN_SPACING_PX = 2.0
#: Second enlargement of a crop, relative to its first (see :func:`_find_in_region`).
RETRY_SCALE = 1.5
#: Square width (px) of a rectified crop, and its unsharp mask (sigma in squares, amount); see
#: :func:`_find_rectified` (chosen on seed 0 frames of benchmarks/pose_detect.py).
RECTIFIED_PX = 12.0
UNSHARP_SIGMA, UNSHARP_AMOUNT = 0.3, 2.0


class BoardNotFound(Exception):
    """No usable board in the image; ``reason`` says why in words."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class BoardPose:
    """A detected board.

    ``T_cam_board`` maps board points into the camera's optical frame; ``covariance`` (6, 6) is that of
    (rvec [rad], tvec [m]) of the same transform; ``corners_px`` (N, 2) are the refined corners and
    ``rms_px`` their reprojection RMS in pixels.
    """

    T_cam_board: Pose
    rvec: FloatArray
    tvec: FloatArray
    covariance: FloatArray
    corners_px: FloatArray
    rms_px: float


def to_gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """A single-channel 8-bit image from a grey or BGR(A) one."""
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return np.asarray(cv2.cvtColor(image, code), dtype=np.uint8)
    raise BoardNotFound(f"image of shape {image.shape} is neither grey nor BGR")


def detect_board(image: NDArray[np.uint8], board: Board, camera: CameraModel,
                 hint: Region | None = None) -> BoardPose:
    """The board's pose in one image; ``hint`` is where it was in the previous frame, if known.

    Raises
    ------
    BoardNotFound
        No complete board in view, or a degenerate detection (the reason says which).
    """
    return pose_from_corners(find_corners(checked_gray(image, camera), board, hint), board, camera)


def checked_gray(image: NDArray[np.uint8], camera: CameraModel) -> NDArray[np.uint8]:
    """The grey image, refused (:class:`BoardNotFound`) unless it has the camera's size."""
    gray = to_gray(image)
    if (gray.shape[1], gray.shape[0]) != camera.size_px:
        raise BoardNotFound(f"image is {gray.shape[1]}x{gray.shape[0]} px but the camera intrinsics are for "
                            f"{camera.size_px[0]}x{camera.size_px[1]} px")
    return gray


def pose_from_corners(corners: NDArray[np.float32], board: Board, camera: CameraModel) -> BoardPose:
    """The board's pose from its refined corners (N, 1, 2) px in reference order: IPPE, then LM."""
    obj = board.object_points()
    ok, rvec0, tvec0 = cv2.solvePnP(obj, corners, camera.matrix, camera.distortion, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise BoardNotFound("solvePnP found no pose for the detected corners")
    refined = cv2.solvePnPRefineLM(obj, corners, camera.matrix, camera.distortion, rvec0, tvec0)
    rvec: FloatArray = np.asarray(refined[0], dtype=np.float64).reshape(3)
    tvec: FloatArray = np.asarray(refined[1], dtype=np.float64).reshape(3)
    projected, jac = cv2.projectPoints(obj, rvec, tvec, camera.matrix, camera.distortion)
    points = np.asarray(corners, dtype=float).reshape(-1, 2)
    residual = (np.asarray(projected, dtype=float).reshape(-1, 2) - points).reshape(-1)
    covariance = _pose_covariance(residual, np.asarray(jac, dtype=float)[:, :6])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = cv2.Rodrigues(rvec)[0], tvec
    rms = float(np.sqrt(np.mean(np.sum(residual.reshape(-1, 2) ** 2, axis=1))))
    return BoardPose(Pose.from_matrix(m), rvec, tvec, covariance, points, rms)


def find_corners(gray: NDArray[np.uint8], board: Board, hint: Region | None = None) -> NDArray[np.float32]:
    """Refined inner corners (N, 1, 2) in OpenCV's row order, starting at the reference corner."""
    return locate_corners(gray, board, hint)[0]


def locate_corners(gray: NDArray[np.uint8], board: Board,
                   hint: Region | None = None) -> tuple[NDArray[np.float32], bool]:
    """:func:`find_corners`, and whether the model fit of :mod:`~services.pose_agent.board_fit` found them."""
    corners, fitted = _search(gray, board, hint)
    if corners is None:
        raise BoardNotFound(f"no {board.cols}x{board.rows} checkerboard (inner corners) in view")
    spacing = _min_spacing_px(corners, board)
    if spacing < MIN_SPACING_PX:
        raise BoardNotFound(f"board too small in the image (corner spacing {spacing:.1f} px < {MIN_SPACING_PX} px)")
    if fitted:  # the model fit used every pixel and knows the board's ends; its X-junctions are too blurred
        return corners, True
    if spacing >= saddle.MIN_SPACING_PX:
        flat = corners.reshape(-1, 2).astype(float)
        refined = saddle.refine_saddles(gray, flat, saddle.grid_axes(flat, board.rows, board.cols))
        corners = np.ascontiguousarray(refined.reshape(-1, 1, 2), dtype=np.float32)
    if _first_square_is_white(gray, corners, board):
        corners = np.ascontiguousarray(corners[::-1])  # OpenCV began at the opposite corner: restore the reference
    return corners, False


def _search(gray: NDArray[np.uint8], board: Board, hint: Region | None) -> tuple[NDArray[np.float32] | None, bool]:
    """Unrefined corners (N, 1, 2) px or None, and whether the model fit found them (see :func:`find_corners`).

    Stages: the hint region; the whole frame (fast check); each X-junction cluster with enough junctions for
    the detectors (:func:`_find_in_region`); then the model fit of :func:`~services.pose_agent.board_fit.fit_board`
    on the hint and on clusters with fewer (a board whose X-junctions the blur took). A hint whose board the
    fit found last frame goes to the fit first: the detectors would spend 0.3-0.5 s failing on it again.
    """
    if hint is not None and hint.fitted:
        fit = fit_board(gray, hint, board)
        if fit is not None:
            return fit[0], True
    if hint is not None:
        corners = _find_in_region(gray, hint, board)
        if corners is not None:
            return corners, False
    found, coarse = cv2.findChessboardCorners(gray, board.pattern_size, flags=FIND_FLAGS)
    if found and coarse is not None:
        return _refine(gray, np.asarray(coarse, dtype=np.float32), board), False
    n = board.cols * board.rows
    regions = board_candidates(gray, n, min_share=FIT_MIN_SHARE)
    for region in regions:
        corners = _find_in_region(gray, region, board) if region.junctions >= MIN_SHARE * n else None
        if corners is not None:
            return corners, False
    for region in ([hint] if hint is not None else []) + regions:
        fit = fit_board(gray, region, board)
        if fit is not None:
            return fit[0], True
    return None, False


def _refine(gray: NDArray[np.uint8], corners: NDArray[np.float32], board: Board) -> NDArray[np.float32]:
    half = int(np.clip(_min_spacing_px(corners, board) / 3.0, 2, 11))
    return np.asarray(cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), SUBPIX_CRITERIA), dtype=np.float32)


def _find_in_region(gray: NDArray[np.uint8], region: Region, board: Board) -> NDArray[np.float32] | None:
    """Corners (N, 1, 2) in full-image pixels found in ``region`` enlarged by its scale, or None.

    A strongly tilted board has its two corner spacings up to 2:1 apart, and the region's scale follows the
    smaller one; the detectors then sometimes merge the longer squares' blobs, so a second, larger scale is
    tried before giving up (for enlarged crops only: large boards are found at full resolution), then the
    rectified crop of :func:`_find_rectified`. Enlarged (small) boards go to the sector-based detector first,
    which finds more of them; full-resolution crops to the classic one first, for its speed. Either's corners
    are only a start: :func:`find_corners` refines them on the original image.
    """
    crop = gray[region.y0:region.y1, region.x0:region.x1]
    if min(crop.shape) < 8:
        return None
    scales = (region.scale(), RETRY_SCALE * region.scale()) if region.scale() > 1 else (1.0,)
    for scale in scales:
        big: NDArray[np.uint8] = np.asarray(
            cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR) if scale > 1 else crop,
            dtype=np.uint8)
        fine = _sector_corners(big, board) if scale > 1 else None
        if fine is None:
            fine = _classic_corners(big, board)
        if fine is None and scale == 1:
            fine = _sector_corners(big, board)
        if fine is not None:
            # pixel centres sit at integer coordinates at both scales: u = (u_big + 0.5) / scale - 0.5
            out = (fine + 0.5) / scale - 0.5 + np.array([region.x0, region.y0], dtype=np.float32)
            return np.ascontiguousarray(out, dtype=np.float32)
    return _find_rectified(gray, region, board) if region.scale() > 1 else None


def _find_rectified(gray: NDArray[np.uint8], region: Region, board: Board) -> NDArray[np.float32] | None:
    """Corners (N, 1, 2) px found in a crop warped so the board's squares are square and RECTIFIED_PX wide.

    A board turned 50-60 degrees with 3 px squares and 1.5-2 px of blur defeats both detectors on an evenly
    enlarged crop: its squares are slivers. The affine warp that maps the region's lattice steps to
    ``RECTIFIED_PX`` (x, y) makes it look frontal, and an unsharp mask restores the squares' contrast the
    blur took (the warp stretches the blur too). The detector's corners are mapped back through the inverse
    warp; their accuracy comes from the saddle refinement on the original image afterwards.
    """
    if region.lattice_px is None:
        return None
    to_rect = RECTIFIED_PX * np.linalg.inv(np.asarray(region.lattice_px, dtype=float).T)
    side = int(RECTIFIED_PX * (max(board.cols, board.rows) + 5))
    centre = np.array([(region.x0 + region.x1 - 1) / 2.0, (region.y0 + region.y1 - 1) / 2.0])
    warp = np.hstack([to_rect, ((side - 1) / 2.0 - to_rect @ centre)[:, None]])
    rect = np.asarray(cv2.warpAffine(gray, warp, (side, side), flags=cv2.INTER_CUBIC,
                                     borderMode=cv2.BORDER_REPLICATE), dtype=np.float32)
    soft = cv2.GaussianBlur(rect, (0, 0), UNSHARP_SIGMA * RECTIFIED_PX)
    sharp = np.clip(rect + UNSHARP_AMOUNT * (rect - soft), 0, 255).astype(np.uint8)
    fine = _sector_corners(sharp, board)
    if fine is None:
        return None
    back = cv2.transform(fine.reshape(-1, 1, 2), cv2.invertAffineTransform(warp))
    return np.ascontiguousarray(back, dtype=np.float32)


def _sector_corners(image: NDArray[np.uint8], board: Board) -> NDArray[np.float32] | None:
    """``findChessboardCornersSB``'s corners (sub-pixel, but 0.15-0.2 px RMS off on enlarged crops of small
    boards, against 0.03-0.05 px after the saddle refinement: benchmarks/pose_detect.py)."""
    found, corners = cv2.findChessboardCornersSB(image, board.pattern_size, flags=SB_FLAGS)
    return np.asarray(corners, dtype=np.float32) if found and corners is not None else None


def _classic_corners(image: NDArray[np.uint8], board: Board) -> NDArray[np.float32] | None:
    found, corners = cv2.findChessboardCorners(image, board.pattern_size, flags=CROP_FLAGS)
    if not found or corners is None:
        return None
    return _refine(image, np.asarray(corners, dtype=np.float32), board)


def _min_spacing_px(corners: NDArray[np.float32], board: Board) -> float:
    grid = corners.reshape(board.rows, board.cols, 2)
    along = np.linalg.norm(np.diff(grid, axis=1), axis=2).min()
    across = np.linalg.norm(np.diff(grid, axis=0), axis=2).min()
    return float(min(along, across))


def _first_square_is_white(gray: NDArray[np.uint8], corners: NDArray[np.float32], board: Board) -> bool:
    """Whether the squares read from corner 0 are the wrong colours: those the board has black lighter, on average,
    than those it has white (the grey level at every square's centre, mapped through the corners' homography).

    All of the board's squares vote: one pair of squares (the check this replaced) read the wrong end on small
    blurred boards (1 in 40 at 2-3 m on tuning seed 3), where a single centre's grey level is mostly its
    neighbours'.
    """
    obj = board.object_points()[:, :2].astype(np.float32)
    homography, _ = cv2.findHomography(obj, corners.reshape(-1, 2))
    if homography is None:
        raise BoardNotFound("detected corners do not form a plane grid")
    squares = [(a, b) for a in range(board.cols + 1) for b in range(board.rows + 1)]
    centres = np.array([[board.square_center(a, b)[:2] for a, b in squares]], dtype=np.float32)
    where = cv2.perspectiveTransform(centres, homography)[0]
    level = np.array([_level_at(gray, p) for p in where])
    black = np.array([board.is_black(a, b) for a, b in squares])
    return bool(level[black].mean() > level[~black].mean())


def _level_at(gray: NDArray[np.uint8], point: FloatArray) -> float:
    """The grey level at ``point`` (x, y) px, interpolated; the nearest edge pixel's outside the image."""
    h, w = gray.shape
    x, y = float(np.clip(point[0], 0, w - 1)), float(np.clip(point[1], 0, h - 1))
    return float(cv2.getRectSubPix(gray, (1, 1), (x, y))[0, 0])


def _pose_covariance(residual: FloatArray, jac: FloatArray) -> FloatArray:
    """Gauss-Newton covariance (6, 6) of (rvec, tvec) from residuals (2N,) and their Jacobian (2N, 6)."""
    dof = max(residual.size - 6, 1)
    s2 = float(residual @ residual) / dof
    info = jac.T @ jac
    try:
        return np.asarray(s2 * np.linalg.inv(info), dtype=float)
    except np.linalg.LinAlgError:
        raise BoardNotFound("board pose is degenerate (singular Jacobian)") from None
