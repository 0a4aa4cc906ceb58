"""``doanet ros2``: a bridge to ROS 2 nodes on rmw_zenoh.

Pure (no zenoh): ``rmw`` (keys, liveliness tokens, QoS strings, gids), ``attachment``, ``ros_types``
(rosbags: CDR, RIHS01 hashes), ``outbound`` / ``inbound`` (conversions), ``bridge`` (the handler).
On zenoh: ``node`` (a ROS 2 node's tokens and publishers), ``service`` (config and run loop).
"""
