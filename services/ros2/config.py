"""Settings of ``doanet ros2`` (light to import: ``--help`` reads them without numpy, zenoh or rosbags)."""

from __future__ import annotations

from dataclasses import dataclass

from doanet.common import keys
from doanet.common.config import ServiceConfig, require, setting
from doanet.services.ros2.rmw import check_topic

DEFAULT_POSE_TOPICS = {"odom": "/odom", "pose": "/amcl_pose", "tf": "/tf"}  # the pose_in kinds and their topics


@dataclass(frozen=True)
class Ros2Config(ServiceConfig):
    domain_id: int = setting(0, "ROS_DOMAIN_ID of the ROS 2 nodes (0..232)")
    node_name: str = setting("doanet_bridge", "name of the bridge's ROS 2 node")
    frame_id: str = setting("map", "fixed frame of everything published (REP 105)")
    tf_prefix: str = setting("", "prefix of the sensors' tf child frames (<prefix><sensor_id>)")
    markers_topic: str = setting("/doanet/markers", "MarkerArray: estimates, 2-sigma ellipsoids, labels, rays")
    sources_topic: str = setting("/doanet/sources", "PoseArray of the estimates")
    source_pose_topic: str = setting("/doanet/source_pose", "PoseWithCovarianceStamped, one per estimate")
    tracks_topic: str = setting("/doanet/tracks", "prefix of one PoseWithCovarianceStamped topic per track, "
                                                  "<prefix>/track_<id> ('' for none)")
    track_idle_s: float = setting(10.0, "a track's topic is withdrawn after this long without an estimate")
    tf_topic: str = setting("/tf", "TFMessage of the sensor poses")
    marker_lifetime_s: float = setting(2.0, "markers vanish after this long without an update")
    ray_length_m: float = setting(5.0, "length of the drawn bearing rays")
    pose_in: str = setting("", "robot pose from ROS 2 for the slam source: odom, pose, tf ('' = none)")
    pose_topic: str = setting("", "topic of pose_in (default /odom, /amcl_pose or /tf)")
    robot_id: str = setting("robot", "pose_in: robot id of doanet/{site}/slam/{robot}")
    world_frame: str = setting("map", "pose_in odom/pose: the header.frame_id accepted")
    tf_parent: str = setting("map", "pose_in=tf: parent (world) frame")
    tf_child: str = setting("base_link", "pose_in=tf: the robot's frame (the extrinsics' reference)")

    def validate(self) -> None:
        super().validate()
        require(0 <= self.domain_id <= 232, "domain_id", "must be in 0..232")
        require(self.pose_in in ("", *DEFAULT_POSE_TOPICS), "pose_in", "must be odom, pose, tf or empty")
        require(keys.is_valid_id(self.robot_id), "robot_id", "not a valid id")
        require(self.node_name.replace("_", "a").isalnum() and not self.node_name[0].isdigit(), "node_name",
                "letters, digits and '_', not starting with a digit")
        require(self.marker_lifetime_s >= 0 and self.ray_length_m > 0, "ray_length_m", "must be > 0")
        require(self.track_idle_s > 0, "track_idle_s", "must be > 0")
        for key in ("markers_topic", "sources_topic", "source_pose_topic", "tf_topic", "pose_topic", "tracks_topic"):
            value = getattr(self, key)
            if value:
                try:
                    check_topic(value)
                except ValueError as exc:
                    require(False, key, str(exc))

        outputs = (self.markers_topic, self.sources_topic, self.source_pose_topic, self.tf_topic)
        require(len(set(outputs)) == len(outputs), "markers_topic", "the four output topics must differ")
        pose_topic = self.pose_topic or DEFAULT_POSE_TOPICS.get(self.pose_in, "")
        require(self.pose_in in ("", "tf") or pose_topic not in outputs, "pose_topic",
                f"{pose_topic} is one of the bridge's own output topics")
