"""Sub-pixel checkerboard corners as the saddle points of the grey level.

Where two dark and two light squares meet, the image is point-symmetric about the corner, and stays so after
any isotropic blur, so its gradient vanishes exactly there: the corner is a saddle point. Over a square's
width a perspective view of the board is nearly affine, which keeps that symmetry, so a quadratic surface
``I ≈ a α² + b αβ + c β² + d α + e β + f`` fitted by weighted least squares in a window centred on the
corner puts its stationary point at the corner, with no bias from blur or from the squares' angles. The
window is laid along the board's own grid (α, β in units of the local corner steps, to half-way towards the
next corners), so a tilted board's narrow squares get a narrow window and no neighbouring corner enters it.
``cv2.cornerSubPix`` instead minimises the dot product of gradients and offsets in a square window, which
neighbouring corners and blur pull aside when squares are only 4-8 px wide.

Each iteration re-samples the window (bilinear) centred on the current estimate and refits, so at
convergence the window is symmetric about the corner; all corners are fitted at once (one matrix product: the
least-squares operator depends only on the window's sampling).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: Window half-width in corner steps: the four squares' edges, not the next corners (at 1.0).
WINDOW_SHARE = 0.5
#: Gaussian weight sigma as a share of the window half-width.
WEIGHT_SHARE = 0.6
#: Boards with a smaller corner spacing (px) keep the detector's corners (too few pixels per square to fit).
MIN_SPACING_PX = 3.0
#: Samples per window side, at most (about one per pixel: more adds no information, fewer wastes some).
MAX_SAMPLES = 17
#: Gaussian pre-smoothing (px) of the image before the fit: averages pixel noise along the edges.
PRESMOOTH_PX = 0.7
#: At most this many fits per corner (they usually converge to 0.001 px in 3-4).
ITERATIONS = 6


def grid_axes(corners_px: FloatArray, rows: int, cols: int) -> FloatArray:
    """Local grid steps (N, 2, 2) px at each corner: ``[:, 0]`` towards the next column, ``[:, 1]`` row."""
    grid = np.asarray(corners_px, dtype=float).reshape(rows, cols, 2)
    along = np.gradient(grid, axis=1)
    across = np.gradient(grid, axis=0)
    return np.stack([along.reshape(-1, 2), across.reshape(-1, 2)], axis=1)


def saddle_operator(samples: int) -> FloatArray:
    """Least-squares operator (5, samples²) giving (a, b, c, d, e) from a window's samples, row-major in
    (β, α), both spanning [-WINDOW_SHARE, WINDOW_SHARE]."""
    t = np.linspace(-WINDOW_SHARE, WINDOW_SHARE, samples)
    beta, alpha = np.meshgrid(t, t, indexing="ij")
    x, y = alpha.ravel(), beta.ravel()
    w = np.exp(-(x ** 2 + y ** 2) / (2.0 * (WEIGHT_SHARE * WINDOW_SHARE) ** 2))
    design = np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)])
    op = np.linalg.pinv(design * w[:, None]) * w[None, :]
    return np.asarray(op[:5], dtype=float)


def refine_saddles(gray: NDArray[np.uint8], corners_px: FloatArray, axes_px: FloatArray,
                   iterations: int = ITERATIONS) -> FloatArray:
    """Corners (N, 2) px moved to the saddle point of the grey level in windows along ``axes_px`` (N, 2, 2).

    A corner whose window leaves the image, whose fit is no saddle or whose step would leave the window keeps
    its previous estimate.
    """
    smooth = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), PRESMOOTH_PX) if PRESMOOTH_PX > 0 else gray
    img = np.asarray(smooth, dtype=np.float64)
    h, w = img.shape
    steps = np.asarray(axes_px, dtype=float)
    reach = WINDOW_SHARE * np.abs(steps).sum(axis=1)  # (N, 2): the window's extent in x and y, px
    samples = int(np.clip(2 * round(float(np.median(np.linalg.norm(steps, axis=2))) * WINDOW_SHARE) + 1, 5,
                          MAX_SAMPLES))
    op = saddle_operator(samples)
    t = np.linspace(-WINDOW_SHARE, WINDOW_SHARE, samples)
    beta, alpha = (g.ravel() for g in np.meshgrid(t, t, indexing="ij"))
    offsets = alpha[None, :, None] * steps[:, None, 0, :] + beta[None, :, None] * steps[:, None, 1, :]  # (N, S, 2)
    out = np.array(corners_px, dtype=float).reshape(-1, 2)
    for _ in range(iterations):
        inside = np.all((out - reach >= 0) & (out + reach < np.array([w - 1, h - 1])), axis=1)
        pts = np.where(inside[:, None, None], out[:, None, :] + offsets, 0.0)
        a, b, c, d, e = op @ _bilinear(img, pts[..., 0], pts[..., 1]).T
        det = 4.0 * a * c - b * b
        safe = np.where(np.abs(det) > 1e-12, det, 1.0)
        local = np.column_stack([(b * e - 2.0 * c * d) / safe, (b * d - 2.0 * a * e) / safe])  # (α, β)
        ok = inside & (det < 0) & np.all(np.abs(local) <= WINDOW_SHARE, axis=1)
        step = np.einsum("nk,nkj->nj", local, steps)
        out[ok] += step[ok]
        if not np.any(ok) or np.abs(step[ok]).max() < 1e-3:
            break
    return out


def _bilinear(img: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
    """``img`` sampled at (x, y) px (arrays of one shape, inside the image but for the last row/column)."""
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    top = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
    bottom = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
    return np.asarray(top * (1 - fy) + bottom * fy, dtype=float)
