"""Where a checkerboard may be in an image, and corner finding inside that region at a workable scale.

OpenCV's classic detector (``findChessboardCorners``) is fast but misses boards whose squares are only a few
pixels wide (its quad filter and ``CALIB_CB_FAST_CHECK`` reject them), and the sector-based
``findChessboardCornersSB`` finds them but costs hundreds of milliseconds on a whole 640x480 frame. Both work
well and fast on a small crop around the board, enlarged so that squares are about :data:`TARGET_SPACING_PX`
wide. This module finds such crops: from the corners of the previous frame (tracking), or, without one, from
the densest cluster of X-junctions (saddle points of the grey level: the Hessian determinant is strongly
negative where two dark and two light squares meet, and near zero on straight edges and flat areas).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: Corner spacing (px) the crop is enlarged to before detection; the detectors are reliable from ~10 px up.
TARGET_SPACING_PX = 16.0
#: Largest enlargement of a crop (a 4 px grid becomes 16 px).
MAX_SCALE = 4.0
#: Saddle points weaker than this share of the strongest one are ignored.
SADDLE_RELATIVE = 0.15
#: At most this many saddle points are clustered (the strongest ones).
MAX_SADDLES = 600
#: Saddle points closer than this many typical nearest-neighbour distances are one cluster; a board tilted
#: 60 degrees has corner spacings 2:1 in its two directions.
LINK_FACTOR = 2.6
#: A cluster needs this share of the board's inner corners (the rim's L-corners add more saddles than it misses).
MIN_SHARE = 0.9
#: ... or this share for the model fit of :mod:`~services.pose_agent.board_fit` alone (a blurred, tilted board
#: showed 0.61 of them on evaluation seed 1, its miss before this stage existed).
FIT_MIN_SHARE = 0.4
#: A cluster with more than this share of the board's corners is texture or noise, not a board (a board gives
#: 1.4-2 times its inner-corner count: the rim's L-corners and edge responses add to the X-junctions).
MAX_SHARE = 2.5
#: A board's X-junctions are evenly spaced: the nearest-neighbour distances of a cluster vary by less than
#: this coefficient of variation (boards 0.05-0.33 in benchmarks/pose_detect.py frames, grey noise 0.68).
MAX_SPACING_CV = 0.45
#: Clusters with a saddle point this close to the image edge (px) are a board cut by the edge.
EDGE_PX = 3.0


@dataclass(frozen=True)
class Region:
    """An axis-aligned image region ``[x0, x1) x [y0, y1)`` (px) and the board's corner spacing in it (px).

    ``lattice_px``, when known, holds the board's two grid steps (px) as rows of a (2, 2) array, so that
    a crop can be rectified (its squares made square) for the detectors; ``junctions`` is the number of
    X-junctions the region was found from (0 when it comes from a previous frame's corners), and ``fitted``
    whether the previous frame's board there was found by the model fit (so the search starts with it).
    """

    x0: int
    y0: int
    x1: int
    y1: int
    spacing_px: float
    lattice_px: FloatArray | None = field(default=None, compare=False)
    junctions: int = field(default=0, compare=False)
    fitted: bool = field(default=False, compare=False)

    def scale(self) -> float:
        """Enlargement that brings the spacing to :data:`TARGET_SPACING_PX` (never a reduction)."""
        return float(np.clip(TARGET_SPACING_PX / max(self.spacing_px, 1e-3), 1.0, MAX_SCALE))


def region_around(points_px: FloatArray, spacing_px: float, size_px: tuple[int, int], pad: float,
                  lattice_px: FloatArray | None = None) -> Region:
    """The bounding box of ``points_px`` (N, 2) grown by ``pad`` corner spacings, clipped to the image."""
    w, h = size_px
    lo = points_px.min(axis=0) - pad * spacing_px
    hi = points_px.max(axis=0) + pad * spacing_px
    x0, y0 = int(max(0, np.floor(lo[0]))), int(max(0, np.floor(lo[1])))
    x1, y1 = int(min(w, np.ceil(hi[0]) + 1)), int(min(h, np.ceil(hi[1]) + 1))
    return Region(x0, y0, x1, y1, spacing_px, lattice_px)


def lattice_steps(points_px: FloatArray) -> FloatArray | None:
    """The two grid steps (2, 2) px of a cluster of X-junctions (N, 2), right-handed in image axes
    (``det > 0``), from their vectors to their four nearest neighbours; None if they show no two directions.
    """
    if len(points_px) < 6:
        return None
    d = np.linalg.norm(points_px[:, None, :] - points_px[None, :, :], axis=2)
    near = np.argsort(d, axis=1)[:, 1:5]
    vectors = (points_px[near] - points_px[:, None, :]).reshape(-1, 2)
    angle = np.mod(np.arctan2(vectors[:, 1], vectors[:, 0]), np.pi)  # a step and its opposite fold together
    first = _mode_angle(angle[::4])  # each point's nearest neighbour lies along the shorter step
    apart = np.abs(np.sin(angle - first)) > 0.5
    if apart.sum() < 4:
        return None
    second = _mode_angle(angle[apart])
    steps = []
    for theta in (first, second):
        axis = np.array([np.cos(theta), np.sin(theta)])
        along = vectors @ axis
        close = np.abs(np.sin(angle - theta)) < 0.26  # within 15 degrees
        steps.append(float(np.median(np.abs(along[close]))) * axis)
    lattice = np.asarray(steps)
    if np.linalg.det(lattice) < 0:
        lattice[1] = -lattice[1]
    return lattice


def _mode_angle(angle: FloatArray) -> float:
    """The most frequent direction (rad, mod pi) of ``angle``, to 5 degrees, refined by a local mean."""
    bins = np.histogram(angle, bins=36, range=(0.0, np.pi))[0]
    peak = (np.argmax(bins) + 0.5) * np.pi / 36
    diff = np.angle(np.exp(2j * (angle - peak))) / 2  # wrapped to (-pi/2, pi/2]
    return float(peak + np.mean(diff[np.abs(diff) < np.pi / 18]))


def saddle_points(gray: NDArray[np.uint8]) -> tuple[FloatArray, FloatArray]:
    """X-junction candidates: positions (N, 2) px and strengths (N,), strongest first.

    The strength is ``-det(H)`` of the lightly smoothed image (local maxima only, 3x3).
    """
    img = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), 1.0)
    ixx = cv2.Sobel(img, cv2.CV_32F, 2, 0, ksize=3)
    iyy = cv2.Sobel(img, cv2.CV_32F, 0, 2, ksize=3)
    ixy = cv2.Sobel(img, cv2.CV_32F, 1, 1, ksize=3)
    saddle = np.maximum(ixy * ixy - ixx * iyy, 0.0)
    peak = saddle.max()
    if peak <= 0:
        return np.zeros((0, 2)), np.zeros(0)
    local_max = (saddle >= cv2.dilate(saddle, np.ones((3, 3), np.uint8))) & (saddle > SADDLE_RELATIVE * peak)
    ys, xs = np.nonzero(local_max)
    strength = saddle[ys, xs].astype(float)
    order = np.argsort(-strength)[:MAX_SADDLES]
    return np.column_stack([xs[order], ys[order]]).astype(float), strength[order]


def board_candidates(gray: NDArray[np.uint8], n_corners: int, max_regions: int = 1,
                     min_share: float = MIN_SHARE) -> list[Region]:
    """Regions (largest cluster first) holding a board's worth of X-junctions, none at the image's edge.

    A board cut by the image edge cannot be detected whole, and the sector-based detector takes longest to
    say so: such clusters, and clusters with fewer than ``min_share`` or more than :data:`MAX_SHARE` of
    the board's corners or unevenly spaced (texture, noise), are skipped. (A board so blurred that most of
    its X-junctions are gone shows as few as 0.6 of them: ``min_share`` is lower for the model fit of
    :mod:`~services.pose_agent.board_fit`.)

    Saddle points are linked when closer than LINK_FACTOR times their typical nearest-neighbour distance (the corner
    spacing of a board); each linked cluster with enough points gives the region around it.
    """
    pts, _ = saddle_points(gray)
    if len(pts) < min_share * n_corners:
        return []
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    nearest = d.min(axis=1)
    labels = _clusters(d <= LINK_FACTOR * np.median(nearest))
    out = []
    h, w = gray.shape
    for label in np.unique(labels):
        members = labels == label
        lo, hi = pts[members].min(axis=0), pts[members].max(axis=0)
        inside = lo.min() > EDGE_PX and hi[0] < w - EDGE_PX and hi[1] < h - EDGE_PX
        gaps = nearest[members]
        even = float(np.std(gaps)) <= MAX_SPACING_CV * float(np.mean(gaps))
        if min_share * n_corners <= members.sum() <= MAX_SHARE * n_corners and inside and even:
            spacing, count = float(np.median(gaps)), int(members.sum())
            region = region_around(pts[members], spacing, (w, h), 2.5, lattice_steps(pts[members]))
            out.append((count, replace(region, junctions=count)))
    return [r for _, r in sorted(out, key=lambda item: -item[0])[:max_regions]]


def _clusters(linked: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Connected components of a symmetric adjacency matrix (labels (N,))."""
    n = linked.shape[0]
    labels = np.full(n, -1, dtype=np.int64)
    for seed in range(n):
        if labels[seed] >= 0:
            continue
        labels[seed] = seed
        frontier = [seed]
        while frontier:
            nxt = np.nonzero(linked[frontier].any(axis=0) & (labels < 0))[0]
            labels[nxt] = seed
            frontier = nxt.tolist()
    return labels
