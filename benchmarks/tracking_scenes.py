"""Scenarios of ``benchmarks/tracking.py``: sensors, moving sources and the bearings they give, scan by scan.

Five sensors stand around an 11 x 9 m area (four corners and the middle of the north side, facing its
centre). Sources walk at ``SPEED_M_S`` on circles whose centres are close enough that the paths cross.
Every ``SCAN_S`` each sensor reports each source with probability ``pd`` (Gaussian bearing noise ``sigma``)
plus Poisson(``clutter``) false bearings uniform in azimuth (and in elevation over ``CLUTTER_EL_RAD`` in
3-D). A linear array (``front_back``) reports the front-half fold of each bearing (``pi - a`` when
``|a| > pi/2``, sensor frame); the anchor is given the unfolded bearing. Everything depends on the seed only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import wrap_angle

FloatArray = NDArray[np.float64]

AREA_M = (11.0, 9.0)
SCAN_S = 0.1
SPEED_M_S = 1.0
CLUTTER_EL_RAD = (-np.pi / 4, np.pi / 4)
_SENSORS_XY = ((0.3, 0.3), (10.7, 0.3), (10.7, 8.7), (0.3, 8.7), (5.5, 8.7))
_HEIGHTS_3D = (0.6, 2.4, 1.0, 2.2, 1.6)
_CENTRES = {1: ((5.5, 4.5),), 2: ((4.3, 4.5), (6.7, 4.5)), 3: ((4.3, 3.6), (6.7, 3.6), (5.5, 5.6)),
            4: ((4.0, 3.3), (7.0, 3.3), (4.0, 5.7), (7.0, 5.7))}
_RADII = {1: 3.0, 2: 2.5, 3: 2.2, 4: 2.0}


@dataclass(frozen=True)
class Scenario:
    """One row of the benchmark: sources, noise, detection and clutter model, array kind, motion, dims."""

    name: str
    sources: int
    sigma_deg: float = 3.0
    pd: float = 0.9
    clutter: float = 0.5
    linear: bool = False
    moving_robot: bool = False
    dims: int = 2


SCENARIOS = (
    Scenario("1 source, no clutter", 1, clutter=0.0),
    Scenario("2 sources + clutter", 2),
    Scenario("3 sources + clutter", 3, sigma_deg=5.0),
    Scenario("4 sources + clutter", 4),
    Scenario("2 sources, front/back linear arrays", 2, linear=True),
    Scenario("2 sources, one moving robot", 2, moving_robot=True),
    Scenario("2 sources, 3-D", 2, dims=3),
)


@dataclass(frozen=True)
class SensorScan:
    """One sensor at one scan: pose (position (3,) m, yaw rad) and its detections.

    azimuth_rad : (n,) sensor-frame azimuths as the sensor reports them (folded for a linear array).
    world_azimuth_rad : (n,) the unambiguous world azimuths of the same detections (for the anchor).
    elevation_rad : (n,) elevations (3-D scenarios) or None. source : (n,) true source index, -1 clutter.
    """

    sensor_id: str
    position_m: FloatArray
    yaw_rad: float
    azimuth_rad: FloatArray
    world_azimuth_rad: FloatArray
    elevation_rad: FloatArray | None
    source: NDArray[np.intp]


@dataclass(frozen=True)
class Run:
    """A generated scenario: scan times (K,) s, true positions (K, S, 3) m, per scan every sensor's scan."""

    scenario: Scenario
    times_s: FloatArray
    truth_m: FloatArray
    scans: tuple[tuple[SensorScan, ...], ...]


def sensor_pose(sc: Scenario, sensor: int, t_s: float) -> tuple[FloatArray, float]:
    """World position (3,) m and yaw (rad) of sensor ``sensor`` at ``t_s``; the last one moves if asked."""
    centre = np.array([AREA_M[0] / 2, AREA_M[1] / 2])
    z = _HEIGHTS_3D[sensor] if sc.dims == 3 else 1.0
    if sc.moving_robot and sensor == len(_SENSORS_XY) - 1:
        leg = 7.0 / SPEED_M_S
        phase = (t_s % (2 * leg)) / leg
        x = 2.0 + 7.0 * (phase if phase <= 1 else 2 - phase)
        yaw = -np.pi / 2 + np.radians(30.0) * np.sin(t_s / 3.0)
        return np.array([x, 8.2, z]), float(wrap_angle(yaw))
    xy = np.array(_SENSORS_XY[sensor])
    yaw = float(np.arctan2(*(centre - xy)[::-1]))
    if sc.linear:
        yaw += np.radians(60.0) * (1 if sensor % 2 else -1)
    return np.array([xy[0], xy[1], z]), float(wrap_angle(yaw))


def truth(sc: Scenario, times_s: FloatArray, rng: np.random.Generator) -> FloatArray:
    """True positions (K, S, 3) in m: circles at ``SPEED_M_S``, centres/radii jittered, phases random."""
    out = np.zeros((len(times_s), sc.sources, 3))
    for i, c in enumerate(_CENTRES[sc.sources]):
        centre = np.asarray(c) + rng.uniform(-0.3, 0.3, 2)
        radius = _RADII[sc.sources] + rng.uniform(-0.2, 0.2)
        sense = rng.choice([-1.0, 1.0])
        angle = rng.uniform(-np.pi, np.pi) + sense * SPEED_M_S / radius * times_s
        out[:, i, 0] = centre[0] + radius * np.cos(angle)
        out[:, i, 1] = centre[1] + radius * np.sin(angle)
        out[:, i, 2] = 1.2 + (0.4 * np.sin(0.3 * times_s + i) if sc.dims == 3 else 0.3)
    return out


def generate(sc: Scenario, seed: int, duration_s: float) -> Run:
    """The scenario's scans for ``duration_s`` seconds; the same seed gives the same run."""
    rng = np.random.default_rng(seed)
    times = np.arange(int(round(duration_s / SCAN_S)), dtype=float) * SCAN_S
    positions = truth(sc, times, rng)
    scans = tuple(tuple(_sensor_scan(sc, i, t, positions[k], rng) for i in range(len(_SENSORS_XY)))
                  for k, t in enumerate(times))
    return Run(sc, times, positions, scans)


def _sensor_scan(sc: Scenario, sensor: int, t_s: float, sources_m: FloatArray,
                 rng: np.random.Generator) -> SensorScan:
    pos, yaw = sensor_pose(sc, sensor, t_s)
    sigma = np.radians(sc.sigma_deg)
    seen = np.flatnonzero(rng.random(len(sources_m)) < sc.pd)
    rel = sources_m[seen] - pos
    az_w = np.arctan2(rel[:, 1], rel[:, 0]) + rng.normal(0.0, sigma, len(seen))
    el = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])) + rng.normal(0.0, sigma, len(seen))
    n_false = rng.poisson(sc.clutter)
    az_w = np.concatenate([az_w, rng.uniform(-np.pi, np.pi, n_false)])
    el = np.concatenate([el, rng.uniform(*CLUTTER_EL_RAD, n_false)])
    src = np.concatenate([seen, -np.ones(n_false, dtype=np.intp)]).astype(np.intp)
    order = rng.permutation(len(src))
    az_w, el, src = wrap_angle(az_w[order]), el[order], src[order]
    az_s = wrap_angle(az_w - yaw)
    if sc.linear:
        az_s = np.where(np.abs(az_s) > np.pi / 2, wrap_angle(np.pi - az_s), az_s)
    return SensorScan(f"s{sensor}", pos, yaw, az_s, az_w, el if sc.dims == 3 else None, src)


def sensor_count() -> int:
    return len(_SENSORS_XY)
