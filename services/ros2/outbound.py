"""doanet messages as standard ROS 2 messages (rosbags objects), in the fixed frame ``map`` (REP 105).

* ``SourceEstimates`` -> ``geometry_msgs/PoseArray`` (every estimate), one
  ``geometry_msgs/PoseWithCovarianceStamped`` per estimate (position covariance in the top-left 3x3 block,
  orientation unknown: identity with zero covariance), and ``visualization_msgs/MarkerArray``: a sphere per
  track, its 2-sigma covariance ellipsoid, a ``track N`` label, and DELETEs for tracks that ended;
* ``SensorPose`` -> ``tf2_msgs/TFMessage`` ``map -> <sensor_id>``;
* ``DoaFrame`` (with the sensor's latest pose) -> a ``LINE_LIST`` marker of its current bearing rays.

Stamps are the doanet capture times (UNIX epoch), positions metres, REP 103 axes. No zenoh, no clock.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from doanet.common.geometry import Pose, bearing_to_world_ray, covariance_ellipsoid
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimate, SourceEstimates
from doanet.services.ros2 import ros_types as rt

NS_SOURCE, NS_COVARIANCE, NS_LABEL, NS_BEARINGS = "doanet/sources", "doanet/covariance", "doanet/labels", \
    "doanet/bearings"
SPHERE_M = 0.15
MIN_AXIS_M = 0.02  # a 2D estimate has no z variance: draw its ellipse as a thin disc
IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)
SPHERE, TEXT, LINE_LIST = 2, 9, 5
ADD, DELETE = 0, 2


def stamp(t_ns: int) -> Any:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return rt.default("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def header(t_ns: int, frame_id: str) -> Any:
    return rt.default("std_msgs/msg/Header", stamp=stamp(t_ns), frame_id=frame_id)


def ros_pose(position_m: tuple[float, ...], orientation_xyzw: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)) -> Any:
    x, y, z = (float(v) for v in position_m)
    qx, qy, qz, qw = (float(v) for v in orientation_xyzw)
    return rt.default("geometry_msgs/msg/Pose", position=rt.default("geometry_msgs/msg/Point", x=x, y=y, z=z),
                      orientation=rt.default("geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw))


def pose_covariance(covariance_m2: tuple[float, ...]) -> np.ndarray:
    """The 6x6 row-major covariance (36,) of ``PoseWithCovariance`` from a 3x3 position covariance (9,)."""
    cov = np.zeros((6, 6))
    cov[:3, :3] = np.asarray(covariance_m2, dtype=float).reshape(3, 3)
    return cov.reshape(36)


def pose_array(est: SourceEstimates, frame_id: str) -> Any:
    return rt.default(rt.POSE_ARRAY, header=header(est.t_ns, frame_id),
                      poses=[ros_pose(s.position_m) for s in est.sources])


def poses_with_covariance(est: SourceEstimates, frame_id: str) -> list[Any]:
    return [rt.default(rt.POSE_COV_STAMPED, header=header(est.t_ns, frame_id),
                       pose=rt.default("geometry_msgs/msg/PoseWithCovariance", pose=ros_pose(s.position_m),
                                       covariance=pose_covariance(s.covariance_m2)))
            for s in est.sources]


def tf_message(poses: list[SensorPose], frame_id: str, child_prefix: str = "") -> Any:
    """``map -> <prefix><sensor_id>`` for each pose (``T_world_sensor`` is tf's parent->child transform)."""
    transforms = []
    for p in poses:
        x, y, z = p.position_m
        qx, qy, qz, qw = p.orientation_xyzw
        transform = rt.default("geometry_msgs/msg/Transform",
                               translation=rt.default("geometry_msgs/msg/Vector3", x=x, y=y, z=z),
                               rotation=rt.default("geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw))
        transforms.append(rt.default(rt.TRANSFORM_STAMPED, header=header(p.t_ns, frame_id),
                                     child_frame_id=child_prefix + p.sensor_id, transform=transform))
    return rt.default(rt.TF_MESSAGE, transforms=transforms)


def _color(r: float, g: float, b: float, a: float) -> Any:
    return rt.default("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a)


def _vec(v: tuple[float, ...]) -> Any:
    return rt.default("geometry_msgs/msg/Vector3", x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _duration(seconds: float) -> Any:
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return rt.default("builtin_interfaces/msg/Duration", sec=sec, nanosec=nanosec)


class MarkerMaker:
    """Builds ``MarkerArray`` messages; remembers which tracks and rays it drew, to delete them later."""

    def __init__(self, frame_id: str = "map", lifetime_s: float = 2.0, ray_length_m: float = 5.0) -> None:
        self.frame_id = frame_id
        self._lifetime = lifetime_s
        self._ray_length_m = ray_length_m
        self._tracks: set[int] = set()
        self._ray_ids: dict[str, int] = {}

    def estimates(self, est: SourceEstimates) -> Any:
        """Sphere, 2-sigma ellipsoid and label per track; DELETE of every marker of a track that ended."""
        markers: list[Any] = []
        for s in est.sources:
            markers += self._track_markers(est.t_ns, s)
        current = {s.track_id for s in est.sources}
        for gone in sorted(self._tracks - current):
            markers += [self._marker(est.t_ns, ns, gone, SPHERE, action=DELETE)
                        for ns in (NS_SOURCE, NS_COVARIANCE, NS_LABEL)]
        self._tracks = current
        return rt.default(rt.MARKER_ARRAY, markers=markers)

    def bearings(self, frame: DoaFrame, pose: SensorPose) -> Any:
        """The sensor's current bearing rays (``ray_length_m`` long), or a DELETE when it hears nothing."""
        marker_id = self._ray_ids.setdefault(frame.sensor_id, len(self._ray_ids))
        world = Pose(pose.position_m, pose.orientation_xyzw)
        points = []
        for d in frame.detections:
            origin, direction = bearing_to_world_ray(world, d.azimuth_rad, d.elevation_rad)
            points += [origin, origin + self._ray_length_m * direction]
        if not points:
            return rt.default(rt.MARKER_ARRAY, markers=[self._marker(frame.t_ns, NS_BEARINGS, marker_id, LINE_LIST,
                                                                     action=DELETE)])
        marker = self._marker(frame.t_ns, NS_BEARINGS, marker_id, LINE_LIST, scale=(0.02, 0.0, 0.0),
                              color=_color(0.1, 0.8, 0.2, 0.9),
                              points=[rt.default("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]),
                                                 z=float(p[2])) for p in points])
        return rt.default(rt.MARKER_ARRAY, markers=[marker])

    def _track_markers(self, t_ns: int, s: SourceEstimate) -> list[Any]:
        drawn = covariance_ellipsoid(s.covariance_m2, min_m=MIN_AXIS_M)  # None: a covariance with NaN
        axes, quat = drawn if drawn is not None else ((MIN_AXIS_M,) * 3, IDENTITY_XYZW)
        label_at = (s.position_m[0], s.position_m[1], s.position_m[2] + 0.3)
        return [
            self._marker(t_ns, NS_SOURCE, s.track_id, SPHERE, pose=ros_pose(s.position_m),
                         scale=(SPHERE_M,) * 3, color=_color(0.9, 0.1, 0.1, 1.0)),
            self._marker(t_ns, NS_COVARIANCE, s.track_id, SPHERE, pose=ros_pose(s.position_m, quat),
                         scale=axes, color=_color(1.0, 0.6, 0.0, 0.35)),
            self._marker(t_ns, NS_LABEL, s.track_id, TEXT, pose=ros_pose(label_at), scale=(0.0, 0.0, 0.25),
                         color=_color(1.0, 1.0, 1.0, 1.0), text=f"track {s.track_id}"),
        ]

    def _marker(self, t_ns: int, ns: str, marker_id: int, kind: int, *, action: int = ADD,
                scale: tuple[float, ...] = (1.0, 1.0, 1.0), **fields: Any) -> Any:
        fields.setdefault("pose", ros_pose((0.0, 0.0, 0.0)))
        return rt.default(rt.MARKER, header=header(t_ns, self.frame_id), ns=ns, id=int(marker_id), type=kind,
                          action=action, scale=_vec(scale), lifetime=_duration(self._lifetime), **fields)
