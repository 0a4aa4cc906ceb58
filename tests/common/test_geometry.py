import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from doanet.common.geometry import (
    Pose,
    angles_from_direction,
    bearing_to_world_ray,
    covariance_ellipsoid,
    direction_from_angles,
    interpolate_pose,
    world_point_to_bearing,
    wrap_angle,
)

angle = st.floats(-10.0, 10.0)
coord = st.floats(-100.0, 100.0)


@given(a=angle)
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    w = float(wrap_angle(a))
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9) and math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_wrap_angle_pi_maps_to_pi() -> None:
    assert float(wrap_angle(math.pi)) == pytest.approx(math.pi)
    assert float(wrap_angle(-math.pi)) == pytest.approx(math.pi)


@given(az=st.floats(-3.1, 3.1), el=st.floats(-1.5, 1.5))
def test_angles_direction_round_trip(az: float, el: float) -> None:
    a, e = angles_from_direction(direction_from_angles(az, el))
    assert float(a) == pytest.approx(az, abs=1e-9) and float(e) == pytest.approx(el, abs=1e-9)


@given(x=coord, y=coord, z=coord, yaw=st.floats(-3.1, 3.1), px=coord, py=coord, pz=coord)
def test_bearing_round_trip_through_world(x: float, y: float, z: float, yaw: float, px: float, py: float,
                                          pz: float) -> None:
    pose = Pose.from_xy_yaw(x, y, yaw, z)
    target = np.array([px, py, pz])
    if np.linalg.norm(target - [x, y, z]) < 1e-3:
        return
    az, el, rng = world_point_to_bearing(pose, target)
    origin, direction = bearing_to_world_ray(pose, az, el)
    assert np.allclose(origin + rng * direction, target, atol=1e-6)


def test_known_bearing() -> None:
    pose = Pose.from_xy_yaw(1.0, 1.0, math.pi / 2)  # facing +y (north)
    az, el, rng = world_point_to_bearing(pose, [0.0, 2.0, 0.0])  # north-west of it: 45 deg to the left
    assert az == pytest.approx(math.pi / 4) and el == pytest.approx(0.0) and rng == pytest.approx(math.sqrt(2))


@given(x=coord, y=coord, yaw=st.floats(-3.1, 3.1), x2=coord, y2=coord, yaw2=st.floats(-3.1, 3.1))
def test_compose_inverse_and_matrix(x: float, y: float, yaw: float, x2: float, y2: float, yaw2: float) -> None:
    a = Pose.from_xy_yaw(x, y, yaw, 0.5)
    b = Pose.from_xy_yaw(x2, y2, yaw2, -0.2)
    assert np.allclose(a.compose(b).matrix(), a.matrix() @ b.matrix(), atol=1e-9)
    assert np.allclose(a.compose(a.inverse()).matrix(), np.eye(4), atol=1e-9)
    assert np.allclose(Pose.from_matrix(a.matrix()).matrix(), a.matrix(), atol=1e-9)
    assert a.yaw_rad == pytest.approx(float(wrap_angle(yaw)), abs=1e-9)


def test_interpolation_is_linear_and_slerp_and_never_extrapolates() -> None:
    p0 = Pose.from_xy_yaw(0.0, 0.0, 0.0)
    p1 = Pose.from_xy_yaw(2.0, 4.0, math.pi / 2)
    mid = interpolate_pose(0, p0, 100, p1, 25)
    assert np.allclose(mid.position_m, [0.5, 1.0, 0.0])
    assert mid.yaw_rad == pytest.approx(math.pi / 8)
    with pytest.raises(ValueError, match="never extrapolated"):
        interpolate_pose(0, p0, 100, p1, 101)


def test_from_matrix_rejects_bad_shape() -> None:
    with pytest.raises(ValueError, match="4x4"):
        Pose.from_matrix(np.eye(3))


ELLIPSE_COV = (0.01, 0.0, 0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0)


def test_ellipsoid_axes_are_four_sigma_long_and_follow_the_covariance() -> None:
    axes, q = covariance_ellipsoid(ELLIPSE_COV)  # type: ignore[misc]
    assert sorted(axes) == pytest.approx([0.02, 0.4, 0.8])  # 2 x 2 sigma; z variance 0: the thinnest drawn
    rot = Rotation.from_quat(q).as_matrix()
    long_axis = rot[:, int(np.argmax(axes))]
    assert abs(long_axis[1]) == pytest.approx(1.0)  # the long axis is world y, where the variance is
    c, s = math.cos(0.5), math.sin(0.5)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    axes, q = covariance_ellipsoid(r @ np.diag([0.09, 0.01, 0.0]) @ r.T)  # type: ignore[misc]
    long_axis = Rotation.from_quat(q).as_matrix()[:, int(np.argmax(axes))]
    assert max(axes) == pytest.approx(1.2)
    assert abs(float(long_axis @ [c, s, 0.0])) == pytest.approx(1.0)
    assert covariance_ellipsoid([math.nan] * 9) is None
