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

from dataclasses import dataclass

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
#: Samples per window side, at most (one per pixel up to 10 px windows; above, sparser samples lose little).
MAX_SAMPLES = 11
#: Gaussian pre-smoothing (px) of the image before the fit: averages pixel noise along the edges.
PRESMOOTH_PX = 0.7
#: At most this many fits per corner (they usually converge to 0.001 px in 3-4).
ITERATIONS = 6


def grid_axes(corners_px: FloatArray, rows: int, cols: int) -> FloatArray:
    """Local grid steps (N, 2, 2) px at each corner: ``[:, 0]`` towards the next column, ``[:, 1]`` row."""
    grid = np.asarray(corners_px, dtype=float).reshape(rows, cols, 2)
    along = np.asarray(np.gradient(grid, axis=1))  # one axis: one array (the stubs say a tuple)
    across = np.asarray(np.gradient(grid, axis=0))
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


@dataclass(frozen=True)
class SaddleFit:
    """Refined corners (N, 2) px; whether each converged (its last step < 0.05 px, a saddle, in the image);
    and its fit's αβ term (N,) (grey levels per grid step squared; 0 outside the image), whose sign, the
    twist, alternates from corner to corner with the squares' colours."""

    corners_px: FloatArray
    converged: NDArray[np.bool_]
    strength: FloatArray

    @property
    def twist(self) -> NDArray[np.int64]:
        return np.sign(self.strength).astype(np.int64)


def refine_saddles(gray: NDArray[np.uint8], corners_px: FloatArray, axes_px: FloatArray,
                   iterations: int = ITERATIONS) -> FloatArray:
    """Corners (N, 2) px moved to the saddle point of the grey level in windows along ``axes_px`` (N, 2, 2).

    A corner whose window leaves the image, whose fit is no saddle or whose step would leave the window keeps
    its previous estimate.
    """
    return fit_saddles(gray, corners_px, axes_px, iterations).corners_px


def fit_saddles(gray: NDArray[np.uint8], corners_px: FloatArray, axes_px: FloatArray,
                iterations: int = ITERATIONS) -> SaddleFit:
    """:func:`refine_saddles` with each corner's convergence and twist (see :class:`SaddleFit`)."""
    steps = np.asarray(axes_px, dtype=float)
    reach = WINDOW_SHARE * np.abs(steps).sum(axis=1)  # (N, 2): the window's extent in x and y, px
    pts0 = np.array(corners_px, dtype=float).reshape(-1, 2)
    # only the board's neighbourhood is smoothed and sampled (a tenth of the frame for a small board)
    pad = 2.0 * float(reach.max(initial=1.0)) + 4.0
    x0, y0 = (max(0, int(v)) for v in np.floor(pts0.min(axis=0) - pad))
    x1 = min(gray.shape[1], int(np.ceil(pts0[:, 0].max() + pad)))
    y1 = min(gray.shape[0], int(np.ceil(pts0[:, 1].max() + pad)))
    if x1 - x0 < 4 or y1 - y0 < 4:  # every corner is off the image
        return SaddleFit(pts0, np.zeros(len(pts0), bool), np.zeros(len(pts0)))
    crop = np.asarray(gray[y0:y1, x0:x1], dtype=np.float32)
    smooth = cv2.GaussianBlur(crop, (0, 0), PRESMOOTH_PX) if PRESMOOTH_PX > 0 else crop
    img = np.asarray(smooth, dtype=np.float64)
    h, w = img.shape
    origin = np.array([x0, y0], dtype=float)
    samples = int(np.clip(2 * round(float(np.median(np.linalg.norm(steps, axis=2))) * WINDOW_SHARE) + 1, 5,
                          MAX_SAMPLES))
    op = saddle_operator(samples)
    t = np.linspace(-WINDOW_SHARE, WINDOW_SHARE, samples)
    beta, alpha = (g.ravel() for g in np.meshgrid(t, t, indexing="ij"))
    offsets = alpha[None, :, None] * steps[:, None, 0, :] + beta[None, :, None] * steps[:, None, 1, :]  # (N, S, 2)
    out = pts0 - origin
    ok, step, b = np.zeros(len(out), bool), np.zeros_like(out), np.zeros(len(out))
    inside = ok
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
        if not np.any(ok) or np.abs(step[ok]).max() < 2e-3:
            break
    converged = ok & (np.linalg.norm(step, axis=1) < 0.05)
    return SaddleFit(out + origin, converged, np.where(inside, b, 0.0))


def asymmetry(gray: NDArray[np.uint8], points_px: FloatArray, axes_px: FloatArray) -> FloatArray:
    """How far (N,) the window at each point is from point symmetry: |I(p) - I(-p)| / (2 |I(p) - mean|).

    Near 0 at a corner (an X-junction is point-symmetric), near 1 at a T-junction such as where two squares
    meet the board's white rim; 1 where the window leaves the image or is flat.
    """
    steps = np.asarray(axes_px, dtype=float)
    pts = np.asarray(points_px, dtype=float).reshape(-1, 2)
    h, w = gray.shape
    reach = WINDOW_SHARE * np.abs(steps).sum(axis=1)
    inside = np.all((pts - reach >= 0) & (pts + reach < np.array([w - 1, h - 1])), axis=1)
    t = np.linspace(-WINDOW_SHARE, WINDOW_SHARE, 7)
    beta, alpha = (g.ravel() for g in np.meshgrid(t, t, indexing="ij"))
    offsets = alpha[None, :, None] * steps[:, None, 0, :] + beta[None, :, None] * steps[:, None, 1, :]
    where = np.where(inside[:, None, None], pts[:, None, :] + offsets, 0.0)
    samples = _bilinear(np.asarray(gray, dtype=np.float64), where[..., 0], where[..., 1])
    odd = np.linalg.norm(samples - samples[:, ::-1], axis=1)  # the reversed grid is the point reflection
    spread = 2.0 * np.linalg.norm(samples - samples.mean(axis=1, keepdims=True), axis=1)
    return np.where(inside & (spread > 1e-6), odd / np.maximum(spread, 1e-6), 1.0)


def _bilinear(img: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
    """``img`` sampled at (x, y) px (arrays of one shape, inside the image but for the last row/column)."""
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    top = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
    bottom = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
    return np.asarray(top * (1 - fy) + bottom * fy, dtype=float)
