"""Direction grids and far-field steering vectors in the sensor frame. Pure numpy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from doanet.common.doa.arrays import SPEED_OF_SOUND_M_S, MicArray
from doanet.common.geometry import direction_from_angles

FloatArray = NDArray[np.floating[Any]]
ComplexArray = NDArray[np.complexfloating[Any, Any]]


@dataclass(frozen=True, eq=False)
class DirectionGrid:
    """A regular azimuth x elevation grid.

    Attributes
    ----------
    azimuth_rad : ndarray, shape (n_az,)
        Ascending azimuths; the full circle ``[-pi, pi)`` when ``wraps`` else the front half ``[-pi/2, pi/2]``.
    elevation_rad : ndarray, shape (n_el,)
        Ascending elevations; ``[0.0]`` for arrays that give no elevation.
    wraps : bool
        True when azimuth is periodic (the first and last columns are neighbours).
    valid : ndarray of bool, shape (n_el, n_az)
        Points inside the array's searched half-space (all True without one).
    """

    azimuth_rad: FloatArray
    elevation_rad: FloatArray
    wraps: bool
    valid: NDArray[np.bool_]

    @property
    def shape(self) -> tuple[int, int]:
        """(n_el, n_az)."""
        return int(self.elevation_rad.size), int(self.azimuth_rad.size)

    @property
    def step_rad(self) -> float:
        """Azimuth grid step in radians."""
        return float(self.azimuth_rad[1] - self.azimuth_rad[0])

    def directions(self) -> FloatArray:
        """Unit vectors of every grid point, shape (n_el * n_az, 3), elevation-major."""
        el, az = np.meshgrid(self.elevation_rad, self.azimuth_rad, indexing="ij")
        return direction_from_angles(az, el).reshape(-1, 3)


def make_grid(array: MicArray, step_deg: float = 1.0, elevation_step_deg: float | None = None) -> DirectionGrid:
    """The search grid an array supports: front half-plane for ``front_back``, elevation if measurable."""
    if not 0.05 <= step_deg <= 30.0:
        raise ValueError(f"grid step must be in [0.05, 30] degrees, got {step_deg}")
    step = np.deg2rad(step_deg)
    if array.ambiguity == "front_back":
        n = round(np.pi / step)
        az = np.linspace(-np.pi / 2, np.pi / 2, n + 1)
        wraps = False
    else:
        n = round(2 * np.pi / step)
        az = -np.pi + 2 * np.pi * np.arange(n) / n
        wraps = True
    if array.measures_elevation:
        el_step = np.deg2rad(elevation_step_deg or step_deg)
        m = round(np.pi / el_step)
        el = np.linspace(-np.pi / 2, np.pi / 2, m + 1)[1:-1]  # the poles have no azimuth
    else:
        el = np.zeros(1)
    ee, aa = np.meshgrid(el, az, indexing="ij")
    valid = np.ones(ee.shape, dtype=bool)
    if array.half_space is not None and array.ambiguity != "front_back":
        valid = direction_from_angles(aa, ee) @ np.asarray(array.half_space) >= -1e-9
    return DirectionGrid(az, el, wraps, valid)


def fold_into_half_space(direction: FloatArray, half_space: tuple[float, float, float] | None) -> FloatArray:
    """Mirror a unit vector (3,) about the plane of normal ``half_space`` if it lies on the other side."""
    if half_space is None:
        return direction
    h = np.asarray(half_space, dtype=float)
    d = float(direction @ h)
    return direction - 2.0 * d * h if d < 0 else direction


def steering(positions_m: FloatArray, freqs_hz: FloatArray, directions: FloatArray) -> ComplexArray:
    """Far-field steering vectors, shape (n_freqs, n_dirs, n_mics), unit modulus.

    ``a[f, g, m] = exp(+2j pi f (p_m . u_g) / c)``: a plane wave from ``u_g`` reaches mic ``m`` earlier by
    ``p_m . u_g / c`` than the origin, which multiplies its STFT by this phase (numpy's FFT sign).
    """
    delays_s = directions @ np.asarray(positions_m, float).T / SPEED_OF_SOUND_M_S  # (G, M)
    return np.exp(2j * np.pi * np.asarray(freqs_hz, float)[:, None, None] * delays_s[None, :, :])
