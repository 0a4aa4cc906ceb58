"""``doanet ros2``: a bridge between doanet and ROS 2 nodes on rmw_zenoh, through the same zenoh router.

Out: ``doanet/{site}/sources``, ``pose/*`` and ``doa/*`` become ``/doanet/markers`` (MarkerArray),
``/doanet/sources`` (PoseArray), ``/doanet/source_pose`` (PoseWithCovarianceStamped per estimate), one
``/doanet/tracks/track_<id>`` (PoseWithCovarianceStamped) per live track and
``/tf`` (``map -> <sensor>``). In (``--pose-in odom|pose|tf``): a robot's pose from ROS 2 is published on
``doanet/{site}/slam/{robot}``, the input of ``doanet pose-agent --source slam``, which applies the
robot-to-array extrinsic. The node (``/doanet_bridge``) and each endpoint are announced with rmw_zenoh's
liveliness tokens, so ``ros2 node list`` / ``ros2 topic list`` see them.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import zenoh

from doanet.common import keys
from doanet.common.codec import encode
from doanet.common.config import ConfigError, ServiceConfig, require, setting
from doanet.common.counters import Counters
from doanet.services.command import Command
from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2.bridge import DEFAULT_POSE_TOPICS, POSE_INPUTS, PoseInput, Ros2Bridge, Topics
from doanet.services.ros2.node import RosNode, RosPublisher, TrackTopics
from doanet.services.ros2.rmw import check_topic
from doanet.services.runtime import Inbox, Presence, serve, setup_logging

log = logging.getLogger("doanet.ros2")
TF_DEPTH = 100  # tf2's own publisher depth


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
        require(self.pose_in in ("", *POSE_INPUTS), "pose_in", "must be odom, pose, tf or empty")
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

    def topics(self) -> Topics:
        return Topics(self.markers_topic, self.sources_topic, self.source_pose_topic, self.tf_topic,
                      self.tracks_topic)

    def pose_input(self) -> PoseInput:
        return PoseInput(self.pose_in, self.robot_id, self.world_frame, self.tf_parent, self.tf_child)


def run(session: zenoh.Session, cfg: Ros2Config, stop: threading.Event, counters: Counters | None = None) -> None:
    """Bridge until ``stop``: declare the node, its publishers and subscriptions; convert in one loop."""
    counters = counters or Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "ros2", inbox)
    bridge = Ros2Bridge(cfg.topics(), cfg.pose_input(), counters, cfg.frame_id, cfg.tf_prefix,
                        cfg.marker_lifetime_s, cfg.ray_length_m)
    for tag, key in (("sources", keys.sources(cfg.site)), ("pose", keys.pose(cfg.site)), ("doa", keys.doa(cfg.site))):
        inbox.subscribe(session, key, tag)
    node, publishers, slam_pub = _declare_ros_side(session, cfg, inbox)
    tracks = TrackTopics(node, rt.POSE_COV_STAMPED, cfg.track_idle_s)
    try:
        while not stop.is_set():
            tracks.withdraw_idle(time.monotonic())
            envelope = inbox.get(0.2)
            if envelope is None:
                continue
            if envelope.query is not None:
                presence.reply(envelope, counters.snapshot)
            elif envelope.tag == "ros" and slam_pub is not None:
                for msg in bridge.on_ros(envelope.key, envelope.payload):
                    slam_pub.put(encode(msg))
            else:
                for topic, cdr in bridge.on_doanet(envelope.tag, envelope.key, envelope.payload):
                    if topic in publishers:
                        publishers[topic].put(cdr)
                    else:
                        tracks.put(topic, cdr, time.monotonic())
    finally:
        tracks.close()
        if slam_pub is not None:
            slam_pub.undeclare()
        node.close()
        presence.close()
        inbox.close()


def _declare_ros_side(session: zenoh.Session, cfg: Ros2Config,
                      inbox: Inbox) -> tuple[RosNode, dict[str, RosPublisher], zenoh.Publisher | None]:
    """The node with its publishers; with ``pose_in``, its subscription and the ``slam`` publisher."""
    node = RosNode(session, cfg.domain_id, cfg.node_name)
    publishers = {topic: node.publisher(topic, ros_type, TF_DEPTH if topic == cfg.tf_topic else 10)
                  for topic, ros_type in cfg.topics().types().items()}
    slam_pub = None
    if cfg.pose_in:
        topic = cfg.pose_topic or DEFAULT_POSE_TOPICS[cfg.pose_in]
        node.subscription(inbox, topic, POSE_INPUTS[cfg.pose_in], "ros", TF_DEPTH if cfg.pose_in == "tf" else 10)
        slam_pub = session.declare_publisher(keys.slam(cfg.site, cfg.robot_id),
                                             congestion_control=zenoh.CongestionControl.BLOCK)
    log.info("ROS 2 node /%s on domain %d (zid %s): publishing %s%s", cfg.node_name, cfg.domain_id,
             node.name.zid, ", ".join(publishers), f"; robot pose from {topic}" if cfg.pose_in else "")
    return node, publishers, slam_pub


def main(cfg: Ros2Config) -> int:
    setup_logging(cfg.log_level)
    try:
        rt.typestore()  # a missing extra stops start-up before zenoh is touched
    except rt.Ros2ExtraMissing as exc:
        raise ConfigError(str(exc)) from None
    serve(cfg, run)
    return 0


COMMAND = Command("ros2", "bridge doanet and ROS 2 (rmw_zenoh): estimates, markers and tf out, robot pose in",
                  Ros2Config, main)
