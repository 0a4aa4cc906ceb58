"""A robot's pose from ROS 2 messages, for the pose agent's ``slam`` source (pure).

Three inputs, one result: ``RobotPose`` = ``T_world_base`` (the robot's tracked frame in the fixed frame,
``map`` by default) at the message's stamp, with the covariance reduced to doanet's two numbers:

* ``nav_msgs/Odometry`` and ``geometry_msgs/PoseWithCovarianceStamped`` (Nav2 AMCL ``/amcl_pose``,
  SLAM Toolbox ``/pose``): ``header.frame_id`` must be the world frame; ``position_sigma_m`` is the square
  root of the largest eigenvalue of the x-y block of the 6x6 covariance (ground robots: z, roll and pitch
  are often filled with placeholders such as 1e6), ``yaw_sigma_rad`` the square root of its yaw entry;
  a covariance that is all zeros or has a negative diagonal means "not given" (the agent's defaults apply);
* ``tf2_msgs/TFMessage`` on ``/tf``: the transform from a configured parent frame to a configured child
  frame, composed along the tree (Nav2's ``map -> odom -> base_link``) from the latest transform of each
  edge, stamped with the newest edge that completed it; tf carries no covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from doanet.common.geometry import Pose
from doanet.common.messages import SensorPose

MAX_TF_DEPTH = 32


@dataclass(frozen=True)
class RobotPose:
    t_ns: int
    frame_id: str
    pose: Pose  # T_world_base
    position_sigma_m: float | None = None
    yaw_sigma_rad: float | None = None


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def pose_of(msg_pose: Any) -> Pose:
    """A ``geometry_msgs/Pose`` as a doanet ``Pose``; ``ValueError`` if not finite or a zero quaternion."""
    p, q = msg_pose.position, msg_pose.orientation
    return _checked((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def _checked(position: tuple[float, ...], quat: tuple[float, ...]) -> Pose:
    values = [float(v) for v in (*position, *quat)]
    norm = math.sqrt(sum(v * v for v in values[3:]))
    if not all(math.isfinite(v) for v in values) or norm < 1e-6:
        raise ValueError("pose has non-finite values or a zero quaternion")
    x, y, z, w = (v / norm for v in values[3:])
    return Pose((values[0], values[1], values[2]), (x, y, z, w))


def sigmas(covariance: Any) -> tuple[float | None, float | None]:
    """(position_sigma_m, yaw_sigma_rad) of a row-major 6x6 pose covariance (36,); None when not given."""
    cov = np.asarray(covariance, dtype=float).reshape(6, 6)
    diag = np.diag(cov)
    if not np.all(np.isfinite(cov)) or np.any(diag < 0) or not np.any(cov):
        return None, None
    xy = 0.5 * (cov[:2, :2] + cov[:2, :2].T)
    return float(math.sqrt(max(float(np.linalg.eigvalsh(xy)[-1]), 0.0))), float(math.sqrt(diag[5]))


def from_pose_with_covariance(msg: Any) -> RobotPose:
    """``geometry_msgs/PoseWithCovarianceStamped`` (or an ``Odometry``: same header and pose fields)."""
    pos_sigma, yaw_sigma = sigmas(msg.pose.covariance)
    return RobotPose(stamp_ns(msg.header.stamp), str(msg.header.frame_id), pose_of(msg.pose.pose),
                     pos_sigma, yaw_sigma)


from_odometry = from_pose_with_covariance


class TfTree:
    """Latest transform of every tf edge; ``push`` returns ``T_parent_child`` whenever the chain is complete."""

    def __init__(self, parent: str, child: str) -> None:
        self.parent, self.child = parent, child
        self._edges: dict[str, tuple[str, int, Pose]] = {}  # child frame -> (parent frame, t_ns, T_parent_child)

    def push(self, msg: Any) -> list[RobotPose]:
        """Take a ``TFMessage``; the robot pose after each transform on the parent->child chain."""
        out: list[RobotPose] = []
        for tf in msg.transforms:
            parent, child = str(tf.header.frame_id).lstrip("/"), str(tf.child_frame_id).lstrip("/")
            t, r = tf.transform.translation, tf.transform.rotation
            self._edges[child] = (parent, stamp_ns(tf.header.stamp), _checked((t.x, t.y, t.z), (r.x, r.y, r.z, r.w)))
            if self._on_chain(child):
                pose = self.lookup()
                if pose is not None:
                    out.append(pose)
        return out

    def lookup(self) -> RobotPose | None:
        """``T_parent_child`` from the latest edges, or None while an edge of the chain is missing."""
        frame, total, newest = self.child, Pose((0.0, 0.0, 0.0)), 0
        for _ in range(MAX_TF_DEPTH):
            if frame == self.parent:
                return RobotPose(newest, self.parent, total)
            edge = self._edges.get(frame)
            if edge is None:
                return None
            frame, newest, total = edge[0], max(newest, edge[1]), edge[2].compose(total)
        return None

    def _on_chain(self, frame: str) -> bool:
        """Whether the edge into ``frame`` lies between child and parent (edges above the parent do not)."""
        walk = self.child
        for _ in range(MAX_TF_DEPTH):
            if walk == self.parent:
                return False
            if walk == frame:
                return True
            edge = self._edges.get(walk)
            if edge is None:
                return False
            walk = edge[0]
        return False


def slam_message(robot_id: str, seq: int, pose: RobotPose) -> SensorPose:
    """The ``doanet/{site}/slam/{robot}`` sample the pose agent's ``slam`` source reads."""
    return SensorPose(sensor_id=robot_id, seq=seq, t_ns=pose.t_ns, position_m=pose.pose.position_m,
                      orientation_xyzw=pose.pose.orientation_xyzw, position_sigma_m=pose.position_sigma_m,
                      yaw_sigma_rad=pose.yaw_sigma_rad, source="slam")
