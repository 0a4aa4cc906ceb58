"""Last resort for boards too small and blurred for any corner detector: fit a model of the board to the image.

A board turned 45-60 degrees at 2-3 m with 25 mm squares has squares 2.4-3.6 px wide across the turn; with
1-2 px of blur one of the checkerboard's two diagonal waves is gone and the squares look like stripes. There
are no X-junctions left for ``findChessboardCorners(SB)`` (on any crop, scale or rectification) to find, but
the board is still all there: its bright rim and the surviving stripes fix the homography from the board's
plane to the image. This module estimates that homography directly:

1. the board's outline: the largest bright connected component of the region (the rim and the white squares
   touching it), its convex hull reduced to a quadrilateral, taken as the rim's outer edge;
2. for each of the four ways the board's outer corners can map onto it (the board is seen from its front,
   so its handedness is known), the homography is refined by ECC (``cv2.findTransformECCWithMask``,
   enhanced correlation: invariant to the image's gain and offset) between a rendered, smoothed template
   of the board and the image; only the board and half of its rim are compared, never the background,
   whose grey level is unknown;
3. the hypothesis with the highest correlation wins if it reaches :data:`MIN_CORRELATION`, and its inner
   corners are the board's, already in reference order (corner 0 has the black square towards +x, +y).

The corners are as good as the homography, fitted to every pixel of the board: 0.07-0.42 px RMS from the
truth on the tuning boards no detector found (the detectors' refined corners: 0.03-0.1 px on the boards they
find), so such a board's pose is good to centimetres at 2-3 m, not millimetres (benchmarks/pose_detect.py).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_region import Region

FloatArray = NDArray[np.float64]
#: Template pixels per board square.
TEMPLATE_PX = 8
#: Margin (squares) of white rim assumed around the squares for the outline (the rendered and common boards');
#: only half a square of it is compared by the fit, so a wider rim costs nothing but a worse start.
RIM_SQUARES = 1.0
#: Smoothing (Gaussian sigma, in squares) of the template; the image is compared as it is. The boards this
#: fit is for are blurred by 0.3-0.8 of a square already; smoothing the image too, or a sharper template,
#: gave 2-10 times larger corner errors and wrong ends on tuning frames (seeds 0 and 3, 0.07-0.42 px RMS
#: at 0.6 against 0.14-0.43 at 0.7 and 0.06-0.77 at 0.5; a template blurred anisotropically, as a blur
#: round in the image is on the tilted board, at the best of four blurs, was no better: 0.05-0.45 px).
TEMPLATE_SIGMA = 0.6
#: Correlation a fitted board must reach, overall and in each of BLOCKS x BLOCKS parts (chosen on tuning seeds
#: 0 and 3 of benchmarks/pose_detect.py: blurred 9x6 boards 0.92-0.98 overall and 0.75-0.93 in the worst part
#: but one at 0.31; boards of eight other sizes, 8x5 to 11x6, fitted as 9x6 up to 0.94 overall, but then at
#: most 0.32 in their worst part).
MIN_CORRELATION = 0.8
BLOCKS = 3
MIN_BLOCK_CORRELATION = 0.5
#: ECC stops after 30 iterations or a correlation gain below 1e-3: more (200, 1e-6) moved no corner by 0.03 px.
ECC_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-3)
FIT_GREYS = (30.0, 225.0)  # black and white of the template (only their contrast matters to ECC)
#: Board x (squares) at the template's left edge: one square of background, then the rim.
ORIGIN_SQUARES = RIM_SQUARES + 2.0


def fit_board(gray: NDArray[np.uint8], region: Region, board: Board) -> tuple[NDArray[np.float32], float] | None:
    """Inner corners (N, 1, 2) px in reference order and the fit's correlation, or None if no fit holds.

    ``region`` is where the board is (see :func:`~services.pose_agent.board_region.board_candidates`).
    """
    crop = gray[region.y0:region.y1, region.x0:region.x1]
    if min(crop.shape) < 12:
        return None
    quad = outline_quad(crop)
    if quad is None:
        return None
    template, mask, outer = board_template(board)
    template = np.asarray(cv2.GaussianBlur(template, (0, 0), TEMPLATE_SIGMA * TEMPLATE_PX), dtype=np.float32)
    best: tuple[float, FloatArray] | None = None
    for shift in range(4):
        h0 = cv2.getPerspectiveTransform(outer.astype(np.float32), np.roll(quad, -shift, axis=0).astype(np.float32))
        fitted = _ecc(template, mask, crop, np.asarray(h0, dtype=np.float64))
        if fitted is not None and (best is None or fitted[0] > best[0]):
            best = fitted
    if best is None or best[0] < MIN_CORRELATION:
        return None
    worst = worst_block_correlation(template, mask, crop, best[1])
    if worst < MIN_BLOCK_CORRELATION:
        return None
    inner = (board.object_points()[:, :2] / board.square_m + ORIGIN_SQUARES) * TEMPLATE_PX - 0.5
    corners = cv2.perspectiveTransform(inner.reshape(-1, 1, 2).astype(np.float64), best[1])
    corners = corners + np.array([region.x0, region.y0], dtype=float)
    if not _inside(corners.reshape(-1, 2), gray.shape):
        return None
    return np.ascontiguousarray(corners, dtype=np.float32), best[0]


def outline_quad(crop: NDArray[np.uint8]) -> FloatArray | None:
    """The four corners (4, 2) px of the largest bright blob's convex hull, in the template's turning sense."""
    _, bright = cv2.threshold(cv2.GaussianBlur(crop, (0, 0), 0.7), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    contours, _ = cv2.findContours(bright, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    hull = cv2.convexHull(max(contours, key=cv2.contourArea))
    perimeter = cv2.arcLength(hull, True)
    for share in (0.02, 0.04, 0.06, 0.08, 0.12):
        quad = cv2.approxPolyDP(hull, share * perimeter, True)
        if len(quad) == 4:
            pts = quad.reshape(4, 2).astype(float)
            return pts if _signed_area(pts) > 0 else pts[::-1].copy()
        if len(quad) < 4:
            return None
    return None


def board_template(board: Board) -> tuple[NDArray[np.float32], NDArray[np.uint8], FloatArray]:
    """The board rendered in its plane at TEMPLATE_PX per square: image, ECC mask, and outer rim corners (4, 2).

    Template pixel (u, v) shows board point ``((u + 0.5) / TEMPLATE_PX - ORIGIN_SQUARES) s`` (and v alike):
    one square of background, the rim, the squares (area-averaged from 4x finer samples).
    """
    fine = 4
    w_sq, h_sq = board.cols + 1 + 2 * RIM_SQUARES + 2, board.rows + 1 + 2 * RIM_SQUARES + 2
    n_u, n_v = int(round(w_sq * TEMPLATE_PX)), int(round(h_sq * TEMPLATE_PX))
    u = (np.arange(n_u * fine) + 0.5) / (fine * TEMPLATE_PX) - ORIGIN_SQUARES  # board x in squares
    v = (np.arange(n_v * fine) + 0.5) / (fine * TEMPLATE_PX) - ORIGIN_SQUARES
    x, y = np.meshgrid(u, v)
    a, b = np.floor(x).astype(int) + 1, np.floor(y).astype(int) + 1  # board square indices (Board.is_black)
    squares = (a >= 0) & (a <= board.cols) & (b >= 0) & (b <= board.rows)
    black = squares & ((a + b) % 2 == 0)
    img = np.where(black, FIT_GREYS[0], FIT_GREYS[1]).astype(np.float32)
    template = np.asarray(cv2.resize(img, (n_u, n_v), interpolation=cv2.INTER_AREA), dtype=np.float32)
    uc = (np.arange(n_u) + 0.5) / TEMPLATE_PX - ORIGIN_SQUARES
    vc = (np.arange(n_v) + 0.5) / TEMPLATE_PX - ORIGIN_SQUARES
    xc, yc = np.meshgrid(uc, vc)
    keep = (xc > -1.5) & (xc < board.cols + 0.5) & (yc > -1.5) & (yc < board.rows + 0.5)  # squares + half the rim
    lo, hi_x, hi_y = -RIM_SQUARES - 1.0, board.cols + RIM_SQUARES, board.rows + RIM_SQUARES
    outer = (np.array([[lo, lo], [hi_x, lo], [hi_x, hi_y], [lo, hi_y]]) + ORIGIN_SQUARES) * TEMPLATE_PX - 0.5
    return template, keep.astype(np.uint8) * 255, outer


def _ecc(template: NDArray[np.float32], mask: NDArray[np.uint8], crop: NDArray[np.uint8],
         h0: FloatArray) -> tuple[float, FloatArray] | None:
    """ECC refinement of the homography ``h0`` (template px -> crop px): (correlation, H), or None."""
    everywhere = np.full(crop.shape, 255, dtype=np.uint8)
    try:
        score, warp = cv2.findTransformECCWithMask(template, crop.astype(np.float32), mask, everywhere,
                                                   np.asarray(h0 / h0[2, 2], dtype=np.float32),
                                                   cv2.MOTION_HOMOGRAPHY, ECC_CRITERIA, 1)
    except cv2.error:  # the iteration diverged (the hypothesis is far off)
        return None
    return float(score), np.asarray(warp, dtype=np.float64)


def worst_block_correlation(template: NDArray[np.float32], mask: NDArray[np.uint8], crop: NDArray[np.uint8],
                             homography: FloatArray) -> float:
    """The lowest correlation of template and image in the BLOCKS x BLOCKS parts of the compared area.

    A board of another size (10x5 squares for 9x6, say) can reach a high correlation overall, matched in its
    middle and out of phase at its ends; a board of the right size matches everywhere.
    """
    h, w = template.shape
    warped = cv2.warpPerspective(crop.astype(np.float32), homography, (w, h),
                                 flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)
    rows, cols = np.nonzero(mask)
    worst = 1.0
    for ys in np.array_split(np.arange(rows.min(), rows.max() + 1), BLOCKS):
        for xs in np.array_split(np.arange(cols.min(), cols.max() + 1), BLOCKS):
            t = template[ys[0]:ys[-1] + 1, xs[0]:xs[-1] + 1].ravel()
            i = warped[ys[0]:ys[-1] + 1, xs[0]:xs[-1] + 1].ravel()
            flat = not (t.std() > 0 and i.std() > 0)  # a part with no contrast shows no board
            worst = min(worst, 0.0 if flat else float(np.corrcoef(t, i)[0, 1]))
    return worst


def _signed_area(pts: FloatArray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _inside(points: FloatArray, shape: tuple[int, ...]) -> bool:
    h, w = shape[:2]
    return bool(np.all(np.isfinite(points)) and np.all((points >= 0) & (points <= np.array([w - 1, h - 1]))))
