"""The bridge's handler: doanet samples in -> ROS 2 CDR out; ROS 2 poses in -> ``slam`` samples out.

No zenoh here (the service shell wires keys); driven by plain calls, deterministic, no clock.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

from doanet.common.codec import DecodeError, decode
from doanet.common.counters import Counters
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimates
from doanet.services.ros2 import inbound
from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2.outbound import MarkerMaker, pose_array, poses_with_covariance, tf_message

log = logging.getLogger("doanet.ros2")

POSE_INPUTS = {"odom": rt.ODOMETRY, "pose": rt.POSE_COV_STAMPED, "tf": rt.TF_MESSAGE}


_KINDS: dict[str, Any] = {"sources": SourceEstimates, "pose": SensorPose, "doa": DoaFrame}  # Any: one class per call


@dataclass(frozen=True)
class Topics:
    """The ROS 2 topics the bridge publishes, each with its message type."""

    markers: str = "/doanet/markers"
    sources: str = "/doanet/sources"
    source_pose: str = "/doanet/source_pose"
    tf: str = "/tf"
    tracks: str = "/doanet/tracks"  # + /track_<id>: one topic per track ('' for none)

    def track(self, track_id: int) -> str:
        return f"{self.tracks}/track_{track_id}"

    def types(self) -> dict[str, str]:
        """The fixed topics (per-track topics come and go with the tracks: PoseWithCovarianceStamped)."""
        return {self.markers: rt.MARKER_ARRAY, self.sources: rt.POSE_ARRAY,
                self.source_pose: rt.POSE_COV_STAMPED, self.tf: rt.TF_MESSAGE}


@dataclass(frozen=True)
class PoseInput:
    """Which ROS 2 pose feeds ``doanet/{site}/slam/{robot_id}``: ``kind`` odom, pose or tf ('' for none)."""

    kind: str = ""
    robot_id: str = "robot"
    world_frame: str = "map"
    tf_parent: str = "map"
    tf_child: str = "base_link"


Out = tuple[str, bytes]  # (ROS 2 topic, CDR payload)


class Ros2Bridge:
    """Turns doanet messages into ROS 2 messages and a ROS 2 robot pose into ``SensorPose`` samples."""

    def __init__(self, topics: Topics, pose_input: PoseInput, counters: Counters, frame_id: str = "map",
                 tf_prefix: str = "", marker_lifetime_s: float = 2.0, ray_length_m: float = 5.0) -> None:
        self.topics = topics
        self.pose_input = pose_input
        self._counters = counters
        self._frame_id = frame_id
        self._tf_prefix = tf_prefix
        self._markers = MarkerMaker(frame_id, marker_lifetime_s, ray_length_m)
        self._latest_pose: dict[str, SensorPose] = {}
        self._tf = inbound.TfTree(pose_input.tf_parent, pose_input.tf_child)
        self._slam_seq = 0

    def on_doanet(self, tag: str, key: str, payload: bytes) -> list[Out]:
        """One ``sources`` / ``pose`` / ``doa`` sample (``tag``); the ROS 2 messages it becomes."""
        kind = _KINDS[tag]
        try:
            msg: Any = decode(payload, kind)
        except DecodeError as exc:
            self._counters.reject(exc.reason, key, exc.detail)
            return []
        out = self._convert(msg)
        self._counters.inc("ros2_published", len(out))
        return out

    def _convert(self, msg: SourceEstimates | SensorPose | DoaFrame) -> list[Out]:
        t = self.topics
        if isinstance(msg, SourceEstimates):
            poses = [rt.serialize(m) for m in poses_with_covariance(msg, self._frame_id)]
            per_track = [(t.track(s.track_id), p) for s, p in zip(msg.sources, poses, strict=True)] if t.tracks else []
            return [(t.markers, rt.serialize(self._markers.estimates(msg))),
                    (t.sources, rt.serialize(pose_array(msg, self._frame_id))),
                    *((t.source_pose, p) for p in poses), *per_track]
        if isinstance(msg, SensorPose):
            self._latest_pose[msg.sensor_id] = msg
            return [(t.tf, rt.serialize(tf_message([msg], self._frame_id, self._tf_prefix)))]
        pose = self._latest_pose.get(msg.sensor_id)
        if pose is None:
            self._counters.inc("bearings_without_pose")
            return []
        return [(t.markers, rt.serialize(self._markers.bearings(msg, pose)))]

    def on_ros(self, key: str, payload: bytes) -> list[SensorPose]:
        """One sample (CDR) of the configured ROS 2 pose topic; the ``slam`` samples it gives (0 or more)."""
        kind = self.pose_input.kind
        try:
            msg = rt.deserialize(payload, POSE_INPUTS[kind])
            poses = self._tf.push(msg) if kind == "tf" else [inbound.from_pose_with_covariance(msg)]
        except ValueError as exc:
            self._counters.reject("ros2_malformed", key, str(exc))
            return []
        out = []
        for pose in poses:
            if kind != "tf" and pose.frame_id.lstrip("/") != self.pose_input.world_frame:  # tf: parent by config
                self._counters.reject("ros2_wrong_frame", key,
                                      f"pose in frame {pose.frame_id!r}, expected {self.pose_input.world_frame!r}")
                continue
            self._slam_seq += 1
            out.append(inbound.slam_message(self.pose_input.robot_id, self._slam_seq, pose))
        self._counters.inc("slam_published", len(out))
        return out
