"""From a measured reference pose (camera or base) to every DOA sensor's pose, with its uncertainty.

``T_world_sensor = T_world_ref ∘ T_ref_sensor``. For a checkerboard, ``T_world_ref = T_world_board ∘
T_cam_board⁻¹`` and the (rvec, tvec) covariance of ``T_cam_board`` is carried through the whole chain by
central differences, so the published sigmas are those of the sensor itself (a lever arm turns camera
rotation error into sensor position error).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from doanet.common.geometry import Pose, wrap_angle
from doanet.services.pose_agent.sources import MeasuredPose

FloatArray = NDArray[np.float64]
_STEP = 1e-6  # rad or m: central-difference step, far below any pose error and far above round-off


def chain(t_ns: int, T_world_ref: Pose, extrinsics: dict[str, Pose], position_sigma_m: float,
          yaw_sigma_rad: float) -> list[MeasuredPose]:
    """Sensor poses from a reference pose with isotropic position and yaw sigmas.

    The yaw error of the reference moves a sensor mounted ``d`` metres off its vertical axis by ``d σ_yaw``
    sideways; that is added in quadrature to the position sigma.
    """
    out = []
    for sensor_id, T_ref_sensor in extrinsics.items():
        lever_m = math.hypot(*T_world_ref.rotation.apply(T_ref_sensor.position_m)[:2])
        sigma = math.hypot(position_sigma_m, lever_m * yaw_sigma_rad)
        out.append(MeasuredPose(sensor_id, T_world_ref.compose(T_ref_sensor), sigma, yaw_sigma_rad, t_ns))
    return out


def board_chain(t_ns: int, rvec: FloatArray, tvec: FloatArray, covariance: FloatArray, T_world_board: Pose,
                extrinsics: dict[str, Pose]) -> list[MeasuredPose]:
    """Sensor poses from a checkerboard detection (rvec, tvec of ``T_cam_board``, covariance (6, 6)).

    ``position_sigma_m`` is the square root of the largest eigenvalue of the sensor position covariance
    (PnP error is elongated along the line of sight; the fusion takes the sigma per axis), ``yaw_sigma_rad``
    that of the sensor's heading in the world x-y plane.
    """
    params = np.concatenate([np.asarray(rvec, float).reshape(3), np.asarray(tvec, float).reshape(3)])
    out = []
    for sensor_id, T_cam_sensor in extrinsics.items():
        pose = _sensor_pose(params, T_world_board, T_cam_sensor)
        jac = _jacobian(params, T_world_board, T_cam_sensor)
        cov = jac @ covariance @ jac.T
        pos_sigma = math.sqrt(max(float(np.linalg.eigvalsh(cov[:3, :3]).max()), 0.0))
        yaw_sigma = math.sqrt(max(float(cov[3, 3]), 0.0))
        out.append(MeasuredPose(sensor_id, pose, pos_sigma, yaw_sigma, t_ns))
    return out


def _sensor_pose(params: FloatArray, T_world_board: Pose, T_cam_sensor: Pose) -> Pose:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(params[:3]).as_matrix()
    m[:3, 3] = params[3:]
    return T_world_board.compose(Pose.from_matrix(m).inverse()).compose(T_cam_sensor)


def _jacobian(params: FloatArray, T_world_board: Pose, T_cam_sensor: Pose) -> FloatArray:
    """d(position x, y, z; yaw) / d(rvec, tvec), shape (4, 6)."""
    jac = np.zeros((4, 6))
    for k in range(6):
        step = np.zeros(6)
        step[k] = _STEP
        plus = _sensor_pose(params + step, T_world_board, T_cam_sensor)
        minus = _sensor_pose(params - step, T_world_board, T_cam_sensor)
        jac[:3, k] = (np.subtract(plus.position_m, minus.position_m)) / (2 * _STEP)
        jac[3, k] = float(wrap_angle(plus.yaw_rad - minus.yaw_rad)) / (2 * _STEP)
    return jac
