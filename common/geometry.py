"""Poses, quaternions and bearing rays (REP 103 frames).

A sensor frame has +x forward, +y left, +z up. ``azimuth_rad`` is measured in
the sensor frame from +x, counter-clockwise about +z, in (-pi, pi];
``elevation_rad`` is measured from the x-y plane, positive up. A ``Pose`` is
``T_world_sensor``: it maps points from the sensor frame to the world frame.
Pure numpy/scipy: no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

FloatArray = NDArray[np.float64]


def wrap_angle(angle_rad: ArrayLike) -> FloatArray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(angle_rad, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return np.asarray(wrapped, dtype=float)


@dataclass(frozen=True)
class Pose:
    """Rigid transform ``T_world_frame``: position (3,) in metres and a unit quaternion (x, y, z, w)."""

    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @staticmethod
    def from_xy_yaw(x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> Pose:
        """Planar pose: a position and a rotation of ``yaw_rad`` about +z."""
        quat = Rotation.from_euler("z", yaw_rad).as_quat()
        return Pose((float(x_m), float(y_m), float(z_m)), _quat_tuple(quat))

    @staticmethod
    def from_matrix(matrix: ArrayLike) -> Pose:
        """Pose from a 4x4 homogeneous matrix."""
        m = np.asarray(matrix, dtype=float)
        if m.shape != (4, 4):
            raise ValueError(f"expected a 4x4 homogeneous matrix, got shape {m.shape}")
        quat = Rotation.from_matrix(m[:3, :3]).as_quat()
        return Pose(_vec_tuple(m[:3, 3]), _quat_tuple(quat))

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.orientation_xyzw)

    @property
    def yaw_rad(self) -> float:
        """Heading of the frame's +x axis projected on the world x-y plane."""
        x_axis = self.rotation.apply([1.0, 0.0, 0.0])
        return float(np.arctan2(x_axis[1], x_axis[0]))

    def matrix(self) -> FloatArray:
        """4x4 homogeneous matrix of the transform."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.as_matrix()
        m[:3, 3] = self.position_m
        return m

    def compose(self, other: Pose) -> Pose:
        """``self * other``: with self = T_a_b and other = T_b_c, returns T_a_c."""
        rot = self.rotation * other.rotation
        pos = np.asarray(self.position_m) + self.rotation.apply(other.position_m)
        return Pose(_vec_tuple(pos), _quat_tuple(rot.as_quat()))

    def inverse(self) -> Pose:
        inv = self.rotation.inv()
        pos = -inv.apply(self.position_m)
        return Pose(_vec_tuple(pos), _quat_tuple(inv.as_quat()))

    def transform_points(self, points: ArrayLike) -> FloatArray:
        """Map points (..., 3) from this frame into the parent frame."""
        p = np.asarray(points, dtype=float)
        return np.asarray(self.rotation.apply(p.reshape(-1, 3)).reshape(p.shape) + self.position_m)


def direction_from_angles(azimuth_rad: ArrayLike, elevation_rad: ArrayLike | None = None) -> FloatArray:
    """Unit direction vectors, shape (*broadcast shape, 3), of azimuth/elevation (elevation 0 when None)."""
    az = np.asarray(azimuth_rad, dtype=float)
    if elevation_rad is None:
        return np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=-1)
    az, el = np.broadcast_arrays(az, np.asarray(elevation_rad, dtype=float))
    cos_el = np.cos(el)
    return np.stack([cos_el * np.cos(az), cos_el * np.sin(az), np.sin(el)], axis=-1)


def unit_vector(azimuth_rad: float, elevation_rad: float = 0.0) -> tuple[float, float, float]:
    """One direction of :func:`direction_from_angles` in plain floats (for loops over a few peaks)."""
    cos_el = math.cos(elevation_rad)
    return cos_el * math.cos(azimuth_rad), cos_el * math.sin(azimuth_rad), math.sin(elevation_rad)


def rotation_matrices(xyzw: ArrayLike) -> FloatArray:
    """Rotation matrices (N, 3, 3) of N unit quaternions (N, 4) in (x, y, z, w) order.

    The same matrices as ``Rotation.from_quat(xyzw).as_matrix()``, written out so that a batch of poses
    needs no scipy object each.
    """
    x, y, z, w = np.asarray(xyzw, dtype=float).reshape(-1, 4).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


def covariance_ellipsoid(cov_m2: ArrayLike, n_sigma: float = 2.0, min_m: float = 0.02) -> tuple[
        tuple[float, float, float], tuple[float, float, float, float]] | None:
    """Full axis lengths (m) and orientation of the ``n_sigma`` ellipsoid of a 3x3 covariance.

    Parameters
    ----------
    cov_m2 : (3, 3) or (9,) covariance in m^2, world frame.
    n_sigma : how many standard deviations the ellipsoid reaches along each principal axis.
    min_m : smallest axis drawn, so a 2-D estimate (no z variance) is a thin disc, not nothing.

    Returns
    -------
    ((dx, dy, dz), quaternion xyzw) of the ellipsoid's axes, or None when the covariance is not finite.
    """
    cov = np.reshape(np.asarray(cov_m2, dtype=float), (3, 3))
    if not np.all(np.isfinite(cov)):
        return None
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    if np.linalg.det(vectors) < 0:  # a rotation, not a reflection, so it has a quaternion
        vectors[:, 0] = -vectors[:, 0]
    axes = np.maximum(2.0 * n_sigma * np.sqrt(np.clip(values, 0.0, None)), min_m)
    return (float(axes[0]), float(axes[1]), float(axes[2])), _quat_tuple(Rotation.from_matrix(vectors).as_quat())


def angles_from_direction(direction: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Azimuth in (-pi, pi] and elevation in [-pi/2, pi/2] of direction vectors (..., 3)."""
    d = np.asarray(direction, dtype=float)
    az = wrap_angle(np.arctan2(d[..., 1], d[..., 0]))
    el = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    return az, np.asarray(el, dtype=float)


def bearing_to_world_ray(
    pose: Pose, azimuth_rad: float, elevation_rad: float | None = None
) -> tuple[FloatArray, FloatArray]:
    """World-frame ray (origin (3,), unit direction (3,)) of a sensor-frame bearing."""
    d_sensor = direction_from_angles(azimuth_rad, elevation_rad)
    return np.asarray(pose.position_m, dtype=float), np.asarray(pose.rotation.apply(d_sensor))


def world_point_to_bearing(pose: Pose, point_m: ArrayLike) -> tuple[float, float, float]:
    """Sensor-frame (azimuth_rad, elevation_rad, range_m) of a world point seen from ``pose``."""
    rel = np.asarray(point_m, dtype=float) - np.asarray(pose.position_m)
    d_sensor = pose.rotation.inv().apply(rel)
    az, el = angles_from_direction(d_sensor)
    return float(az), float(el), float(np.linalg.norm(rel))


def interpolate_pose(t0_ns: int, p0: Pose, t1_ns: int, p1: Pose, t_ns: int) -> Pose:
    """Pose at ``t_ns`` between two stamped poses: position linear, orientation slerp.

    ``t_ns`` must lie in [t0_ns, t1_ns]; this never extrapolates.
    """
    if not t0_ns <= t_ns <= t1_ns:
        raise ValueError(f"t_ns={t_ns} outside [{t0_ns}, {t1_ns}]: poses are never extrapolated")
    if t1_ns == t0_ns:
        return p0
    u = (t_ns - t0_ns) / (t1_ns - t0_ns)
    pos = (1.0 - u) * np.asarray(p0.position_m) + u * np.asarray(p1.position_m)
    slerp = Slerp([0.0, 1.0], Rotation.from_quat([p0.orientation_xyzw, p1.orientation_xyzw]))
    return Pose(_vec_tuple(pos), _quat_tuple(slerp([u]).as_quat()[0]))


def _vec_tuple(v: ArrayLike) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


def _quat_tuple(q: ArrayLike) -> tuple[float, float, float, float]:
    a = np.asarray(q, dtype=float).reshape(4)
    a = a / np.linalg.norm(a)
    if a[3] < 0:  # one canonical sign, so equal rotations compare equal
        a = -a
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]))
