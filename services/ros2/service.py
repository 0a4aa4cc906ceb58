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

import zenoh

from doanet.common import keys
from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2.bridge import POSE_INPUTS, PoseInput, Ros2Bridge, Topics
from doanet.services.ros2.config import DEFAULT_POSE_TOPICS, Ros2Config
from doanet.services.ros2.node import RosNode, RosPublisher, TrackTopics
from doanet.services.runtime import Inbox, Presence, serve, setup_logging

log = logging.getLogger("doanet.ros2")
TF_DEPTH = 100  # tf2's own publisher depth


def topics_of(cfg: Ros2Config) -> Topics:
    return Topics(cfg.markers_topic, cfg.sources_topic, cfg.source_pose_topic, cfg.tf_topic, cfg.tracks_topic)


def pose_input_of(cfg: Ros2Config) -> PoseInput:
    return PoseInput(cfg.pose_in, cfg.robot_id, cfg.world_frame, cfg.tf_parent, cfg.tf_child)


def run(session: zenoh.Session, cfg: Ros2Config, stop: threading.Event, counters: Counters | None = None) -> None:
    """Bridge until ``stop``: declare the node, its publishers and subscriptions; convert in one loop."""
    counters = counters or Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "ros2", inbox)
    bridge = Ros2Bridge(topics_of(cfg), pose_input_of(cfg), counters, cfg.frame_id, cfg.tf_prefix,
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
                  for topic, ros_type in topics_of(cfg).types().items()}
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
    rt.typestore()  # a missing 'ros2' extra stops start-up (MissingExtra) before zenoh is touched
    serve(cfg, run)
    return 0
