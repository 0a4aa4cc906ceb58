"""Contested tracks: a position that rests on one bearing which another sensor's free bearing crosses elsewhere.

Issue 11's ``two_sources`` demo (``benchmarks/demo_audio --trace``): at start-up the walker is heard by
kinect-e and kinect-s, almost in line with it, and the radio by kinect-w and the rover. The walker's track
takes the rover's bearing of the radio too: along the kinect-e / kinect-s line that bearing is all that
places the track, so the track sits where it crosses the line, 0.4-0.9 m from the walker, and slides 1-5 m
along it when the rover walks. Nothing in the track's own bearings is inconsistent; what gives it away is
kinect-w's free bearing of the radio, crossing that same rover bearing at one point scan after scan.

A claimed bearing is *pivotal* when the track's other bearings of the scan do not locate it (its Fisher
information without that bearing leaves a direction with a sigma over ``LOCATED_M``). It is *contested* at
a point ``P`` when a free bearing (a detection no confirmed track claimed) of a sensor that gave the track
no bearing this scan crosses it there, in front of both sensors, at ``CROSS_DEG`` or more, and ``P`` is more
than ``APART_M`` from the track: the pivotal bearing may be an untracked source's at ``P``, and then the
track's position is not known. (A sensor that does hear the track has its own source's reflections among
its other detections: in the one-speaker ``default`` scene those held 2-4 % of the good estimates.) Two rays
always cross somewhere (clutter does too); a source keeps its crossing where it is, so ``Contest`` counts
the scans in a row contested within ``SAME_POINT_M`` of the last contested point, and the fusion holds a
track back (does not publish it) while that count is ``HOLD_SCANS`` or more. The track itself goes on as
before (claims, updates, life cycle and id are untouched); only what is published changes.

``misfit_sigmas`` (how far bearings miss a place, in their sigmas) is the tracker's test of a track back from
a pause: bearings that fit no one place after its update mean its source jumped (``jump_sigmas``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from doanet.common.geometry import direction_from_angles
from doanet.services.fusion.bearing_model import bearing_noise, predict_bearings, residual
from doanet.services.fusion.births import LOCATED_M, WITNESS_RANGE_M, bearing_information
from doanet.services.fusion.claims import measured_angles, sensor_arrays
from doanet.services.fusion.observations import Bearings, FloatArray

CROSS_DEG = 20.0
APART_M = 1.0
SAME_POINT_M = 0.5
HOLD_SCANS = 3
# In 3-D two rays cross where they pass within this many of their bearing sigmas (at that range) of each other.
GAP_SIGMAS = 3.0


@dataclass
class Contest:
    """Scans in a row a track was contested near ``point_m``; once held, held until a scan locates it."""

    scans: int = 0
    point_m: FloatArray | None = None

    @property
    def held(self) -> bool:
        return self.scans >= HOLD_SCANS

    def update(self, points_m: list[FloatArray], located: bool) -> None:
        """This scan's contested points (none: not contested) and whether its bearings alone locate the track.

        The count goes on if one of the points is within ``SAME_POINT_M`` of the last contested point, and
        starts again at 1 from the first one otherwise. A held track stays held until a scan neither contests
        nor fails to locate it: its position came from the contested bearing, and a near-degenerate pair of
        sensors left to it only carries that position on (``two_sources`` seed 3: 1.3 m off for 0.6 s).
        """
        same = [p for p in points_m if self.point_m is not None
                and float(np.linalg.norm(p - self.point_m)) <= SAME_POINT_M]
        if self.held and (points_m or not located):
            self.scans += 1
        else:
            self.scans = self.scans + 1 if same else 1 if points_m else 0
        self.point_m = same[0] if same else points_m[0] if points_m else self.point_m if self.held else None


def _information(bearings: Bearings, rows: list[int], position_m: FloatArray) -> FloatArray:
    """(K, d, d) Fisher information about ``position_m`` (d,) of each of ``rows``' bearings; none from a
    sensor within ``WITNESS_RANGE_M`` of it (every bearing of a sensor fits a point on the sensor: a track
    that slid onto a kinect would otherwise count as located there)."""
    d = len(position_m)
    sensors, _, _ = sensor_arrays(bearings)
    away = np.linalg.norm(sensors[bearings.obs[rows], :d] - position_m[None, :], axis=1) > WITNESS_RANGE_M
    return bearing_information(bearings, rows, position_m)[3] * away[:, None, None]


def locates(bearings: Bearings, rows: list[int], position_m: FloatArray) -> bool:
    """Whether ``rows``' bearings alone locate ``position_m`` (d,) to ``LOCATED_M`` in every direction."""
    return bool(rows) and unseen_directions(bearings, rows, position_m).shape[1] == 0


def unseen_directions(bearings: Bearings, rows: list[int], position_m: FloatArray) -> FloatArray:
    """(d, k) orthonormal directions along which ``rows``' bearings leave ``position_m`` (d,) a sigma over
    ``LOCATED_M`` (k = 0: they locate it; no rows: every direction)."""
    d = len(position_m)
    if not rows:
        return np.eye(d)
    w, v = np.linalg.eigh(_information(bearings, rows, position_m).sum(axis=0))
    return np.asarray(v[:, w * LOCATED_M**2 < 1.0], dtype=float)


def pivotal(bearings: Bearings, rows: list[int], position_m: FloatArray) -> list[int]:
    """The rows of ``rows`` (a track's claimed bearings, one per sensor) without which the others do not
    locate ``position_m`` (d,) to ``LOCATED_M``: each alone places the track along some direction."""
    if not rows:
        return []
    each = _information(bearings, rows, position_m)
    lo = np.linalg.eigvalsh(each.sum(axis=0)[None] - each)[:, 0]
    return [r for r, w in zip(rows, lo, strict=True) if w * LOCATED_M**2 < 1.0]


def contested_points(bearings: Bearings, rows: list[int], free_rows: list[int], position_m: FloatArray) -> \
        list[FloatArray]:
    """Where free bearings of sensors not in ``rows`` cross the track's pivotal bearings more than ``APART_M``
    from it, nearest first. ``position_m`` (d,) is the track's position, ``rows`` its claimed bearings,
    ``free_rows`` the bearings of the detections no confirmed track claimed."""
    d = len(position_m)
    heard = set(bearings.obs[rows].tolist())
    points = []
    for r in pivotal(bearings, rows, position_m):
        for f in free_rows:
            p = None if bearings.obs[f] in heard else _crossing(bearings, r, f, d)
            if p is not None and float(np.linalg.norm(p - position_m)) > APART_M:
                points.append(p)
    return sorted(points, key=lambda p: float(np.linalg.norm(p - position_m)))


def misfit_sigmas(bearings: Bearings, rows: list[int], position_m: FloatArray) -> float:
    """How far ``rows``' bearings miss ``position_m`` (d,): the rms of their residuals in their own sigmas
    (about 1 or less for bearings of one source at that place)."""
    sensors, sigma, pos_sigma = sensor_arrays(bearings)
    obs = bearings.obs[rows]
    z_hat, _, rng = predict_bearings(position_m[None, :], sensors[obs])
    res = residual(measured_angles(bearings, len(position_m))[rows], z_hat[0])  # (K, m) rad
    noise = bearing_noise(sigma[obs], pos_sigma[obs], rng)[0]  # (K,) rad^2
    return math.sqrt(float(np.mean(res**2 / noise[:, None])))


def _ray(bearings: Bearings, row: int, d: int) -> tuple[FloatArray, FloatArray, float]:
    """Origin (d,), unit direction (d,) and bearing sigma (rad) of one hypothesis' ray."""
    o = bearings.observations[int(bearings.obs[row])]
    el = None if d == 2 or bearings.elevation_rad is None else bearings.elevation_rad[row]
    u = direction_from_angles(bearings.azimuth_rad[row], el)[:d]
    return np.asarray(o.position_m[:d], dtype=float), u / np.linalg.norm(u), o.sigma_rad


def _crossing(bearings: Bearings, a: int, b: int, d: int) -> FloatArray | None:
    """The point where rays ``a`` and ``b`` cross (in 3-D: the middle of their closest approach, if they pass
    within ``GAP_SIGMAS``), in front of both and at ``CROSS_DEG`` or more; else None."""
    sa, ua, sig_a = _ray(bearings, a, d)
    sb, ub, sig_b = _ray(bearings, b, d)
    cos = float(ua @ ub)
    if abs(cos) > math.cos(math.radians(CROSS_DEG)):
        return None
    # Closest approach of sa + ta ua and sb + tb ub: the normal equations of |sa + ta ua - sb - tb ub|^2.
    w = sa - sb
    den = 1.0 - cos * cos
    ta = (cos * float(ub @ w) - float(ua @ w)) / den
    tb = (float(ub @ w) - cos * float(ua @ w)) / den
    if ta <= 0 or tb <= 0:
        return None
    pa, pb = sa + ta * ua, sb + tb * ub
    if float(np.linalg.norm(pa - pb)) > GAP_SIGMAS * math.hypot(sig_a * ta, sig_b * tb):
        return None
    return np.asarray((pa + pb) / 2, dtype=float)
