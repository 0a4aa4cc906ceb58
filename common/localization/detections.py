"""Unlabelled detections of several sources: a padded (sensor x detection) table and candidate points."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import direction_from_angles
from .inputs import per_sensor
from .intersections import closest_points
from .model import FloatArray, Problem

# Ray pairs crossing at less than this angle make poor candidates (their intersection is ill-conditioned).
MIN_CROSSING_SIN = np.sin(np.deg2rad(2.0))


@dataclass(frozen=True)
class DetectionTable:
    """Detections of N sensors padded to M per sensor; padding has ``valid`` False.

    positions_m (N, d); azimuth_rad, elevation_rad (N, M) (elevation None in 2-D); valid (N, M);
    sigma_rad, elevation_sigma_rad, position_sigma_m (N,) (the last two may be None).
    group (N, M) or None: detections of one sensor with the same label are exclusive (a front_back detection and
    its mirror): a source uses at most one of them, and using one spends all. None: every detection alone.
    """

    positions_m: FloatArray
    azimuth_rad: FloatArray
    elevation_rad: FloatArray | None
    valid: NDArray[np.bool_]
    sigma_rad: FloatArray
    elevation_sigma_rad: FloatArray | None = None
    position_sigma_m: FloatArray | None = None
    group: NDArray[np.intp] | None = None

    @property
    def dims(self) -> int:
        return int(self.positions_m.shape[1])

    def directions(self) -> FloatArray:
        """Unit vectors (N, M, d) of every detection (zeros where padded)."""
        az = np.where(self.valid, self.azimuth_rad, 0.0)
        if self.elevation_rad is None:
            return np.stack([np.cos(az), np.sin(az)], axis=-1)
        return direction_from_angles(az, np.where(self.valid, self.elevation_rad, 0.0))

    def spent(self, used: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Detections (N, M) no source may take once those ``used`` are taken: each with its exclusive group."""
        if self.group is None:
            return used
        same = self.group[:, :, None] == self.group[:, None, :]  # (N, M, M)
        return np.asarray(np.any(same & used[:, None, :], axis=2))

    def problem(self, choice: NDArray[np.intp]) -> Problem:
        """The single-source problem using detection ``choice[i]`` of sensor i (rows with -1 dropped)."""
        rows = np.flatnonzero(choice >= 0)
        cols = choice[rows]
        meas = self.azimuth_rad[rows, cols]
        sig = self.sigma_rad[rows]
        if self.elevation_rad is not None:
            esig = sig if self.elevation_sigma_rad is None else self.elevation_sigma_rad[rows]
            meas, sig = np.concatenate([meas, self.elevation_rad[rows, cols]]), np.concatenate([sig, esig])
        ps = None if self.position_sigma_m is None else self.position_sigma_m[rows][None]
        return Problem(self.positions_m[rows][None], meas[None], sig[None], ps)


def table(
    positions_m: ArrayLike,
    azimuth_rad: Sequence[ArrayLike],
    sigma_rad: ArrayLike,
    *,
    elevation_rad: Sequence[ArrayLike] | None = None,
    elevation_sigma_rad: ArrayLike | None = None,
    position_sigma_m: ArrayLike | None = None,
    exclusive_groups: Sequence[ArrayLike] | None = None,
) -> DetectionTable:
    """Validate per-sensor detection lists into a :class:`DetectionTable` (ValueError on bad shapes).

    ``exclusive_groups[i]`` labels sensor i's detections (any integers, shape (M_i,)); equal labels are exclusive.
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError(f"positions_m must have shape (N, 2) or (N, 3), got shape {pos.shape}")
    n, d = pos.shape
    if len(azimuth_rad) != n:
        raise ValueError(f"azimuth_rad must hold one sequence of detections per sensor ({n}), got {len(azimuth_rad)}")
    if (d == 3) != (elevation_rad is not None):
        raise ValueError("elevation_rad is required with (N, 3) positions and forbidden with (N, 2)")
    az_lists = [np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in azimuth_rad]
    m = max([len(a) for a in az_lists] + [1])
    az, valid = np.zeros((n, m)), np.zeros((n, m), dtype=bool)
    el = None if elevation_rad is None else np.zeros((n, m))
    for i, a in enumerate(az_lists):
        if a.ndim != 1:
            raise ValueError(f"azimuth_rad[{i}] must be 1-D, got shape {a.shape}")
        az[i, : len(a)], valid[i, : len(a)] = a, np.isfinite(a)
        if el is not None and elevation_rad is not None:
            e = np.atleast_1d(np.asarray(elevation_rad[i], dtype=np.float64))
            if e.shape != a.shape:
                raise ValueError(f"elevation_rad[{i}] must have shape {a.shape}, got {e.shape}")
            el[i, : len(e)] = e
            valid[i, : len(a)] &= np.isfinite(e)
    valid &= np.all(np.isfinite(pos), axis=1, keepdims=True)
    group = None if exclusive_groups is None else _groups(exclusive_groups, [len(a) for a in az_lists], m)
    esig = None if elevation_sigma_rad is None else per_sensor(elevation_sigma_rad, n, "elevation_sigma_rad",
                                                                positive=True)
    psig = None if position_sigma_m is None else per_sensor(position_sigma_m, n, "position_sigma_m",
                                                             positive=False)
    return DetectionTable(np.nan_to_num(pos), np.nan_to_num(az), el, valid,
                          per_sensor(sigma_rad, n, "sigma_rad", positive=True), esig, psig, group)


def _groups(labels: Sequence[ArrayLike], counts: list[int], m: int) -> NDArray[np.intp]:
    """Exclusive groups (N, M): each detection's group is the first slot with its label; padding its own slot."""
    if len(labels) != len(counts):
        raise ValueError(f"exclusive_groups must hold one sequence per sensor ({len(counts)}), got {len(labels)}")
    lab = np.zeros((len(counts), m))
    for i, (a, k) in enumerate(zip(labels, counts, strict=True)):
        row = np.atleast_1d(np.asarray(a, dtype=np.float64))
        if row.shape != (k,):
            raise ValueError(f"exclusive_groups[{i}] must have shape ({k},), got {row.shape}")
        lab[i, :k] = row
    filled = np.arange(m)[None, :] < np.asarray(counts)[:, None]
    same = (lab[:, :, None] == lab[:, None, :]) & filled[:, :, None] & filled[:, None, :]
    return np.where(filled, np.argmax(same, axis=2), np.arange(m)).astype(np.intp)


def candidates(tab: DetectionTable, partners: int | None = None, anchors: int | None = None) -> FloatArray:
    """Ray intersections of pairs of detections of different sensors, in front of both; shape (C, d).

    ``partners`` limits each sensor i to pairs with sensors i+1 .. i+partners (cyclically), so C grows as
    N * partners * M^2 instead of (N M)^2 / 2; None pairs every sensor with every other. ``anchors`` pairs only
    the rays of that many sensors with detections, evenly spread over their order (``partners`` then counts
    among the anchors), so C stays bounded however large N grows; None uses every sensor.
    """
    n = len(tab.positions_m)
    sensor, slot = np.nonzero(tab.valid)
    rank = sensor
    heard = np.unique(sensor)
    if anchors is not None and len(heard) > anchors:
        chosen = heard[np.round(np.linspace(0, len(heard) - 1, anchors)).astype(np.intp)]
        keep = np.isin(sensor, chosen)
        sensor, slot, n = sensor[keep], slot[keep], len(chosen)
        rank = np.searchsorted(chosen, sensor)
    k = tab.directions()[sensor, slot]
    s = tab.positions_m[sensor]
    i, j = np.triu_indices(len(sensor), k=1)
    gap = (rank[j] - rank[i]) % n
    keep = sensor[i] != sensor[j]
    if partners is not None and 2 * partners < n - 1:
        keep &= (gap <= partners) | (gap >= n - partners)
    i, j = i[keep], j[keep]
    pts, t_i, t_j, _ = closest_points(s[i], k[i], s[j], k[j])
    sin2 = 1.0 - np.sum(k[i] * k[j], axis=-1) ** 2
    good = (t_i > 0) & (t_j > 0) & (sin2 > MIN_CROSSING_SIN**2)
    return np.asarray(pts[good], dtype=np.float64)
