"""The real bridge on a real zenoh router, seen by a zenoh client that behaves as a ROS 2 node on rmw_zenoh.

The client finds the bridge the way ``ros2 topic list`` does (liveliness tokens under ``@ros2_lv/<domain>``),
subscribes to the exact rmw_zenoh data key, and decodes key, attachment and CDR; it publishes Odometry the
way an rmw_zenoh publisher does, which must come out of the pose agent as a ``SensorPose``.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.config import ServiceConfig
from doanet.common.messages import SensorPose, SourceEstimate, SourceEstimates
from doanet.common.zenoh_session import open_session
from doanet.services.pose_agent import service as pose_agent
from doanet.services.ros2 import outbound as ob
from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2 import service as ros2
from doanet.services.ros2.attachment import Attachment, decode_attachment, encode_attachment
from doanet.services.ros2.rmw import Endpoint, NodeName, endpoint_token, entity_gid, parse_token, parse_topic_key

DEADLINE_S = 30.0


@contextmanager
def running(cfg: ServiceConfig, run: Callable[[zenoh.Session, Any, threading.Event], None]) -> Iterator[None]:
    """A service's ``run`` loop on its own session in a thread, stopped and closed at the end."""
    stop = threading.Event()
    with open_session(cfg) as session:
        thread = threading.Thread(target=run, args=(session, cfg, stop), daemon=True)
        thread.start()
        try:
            yield
        finally:
            stop.set()
            thread.join(timeout=10)


def _graph(client: zenoh.Session, domain_id: int) -> list[tuple[NodeName, Endpoint | None]]:
    """What rmw_zenoh's graph cache would see: every liveliness token of the domain, parsed."""
    replies = client.liveliness().get(f"@ros2_lv/{domain_id}/**", timeout=5.0)
    return [parse_token(str(r.ok.key_expr)) for r in replies if r.ok is not None]


def _wait_graph(client: zenoh.Session, domain_id: int, want: set[tuple[str, str]],
                absent: frozenset[tuple[str, str]] | set[tuple[str, str]] = frozenset()) -> list[Any]:
    """The graph once it holds every ``want`` endpoint and none of ``absent``."""
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        graph = _graph(client, domain_id)
        seen = {(ep.kind, ep.topic) for _, ep in graph if ep is not None}
        if want <= seen and not absent & seen:
            return graph
        time.sleep(0.1)  # polling the graph, as the ROS 2 daemon does
    raise AssertionError(f"the ROS graph never held {want} without {set(absent)}")


def test_a_ros2_node_sees_the_bridge_and_decodes_its_markers(router_endpoint: str, client: zenoh.Session) -> None:
    cfg = ros2.Ros2Config(connect=(router_endpoint,), domain_id=5, pose_in="odom", track_idle_s=0.5)
    received: queue.Queue[tuple[str, bytes, bytes | None]] = queue.Queue()
    key = f"5/doanet/markers/visualization_msgs::msg::dds_::MarkerArray_/{rt.type_hash(rt.MARKER_ARRAY)}"
    sub = client.declare_subscriber(key, lambda s: received.put(
        (str(s.key_expr), s.payload.to_bytes(), None if s.attachment is None else s.attachment.to_bytes())))
    est = SourceEstimates(site="lab", seq=1, t_ns=time.time_ns(), dims=2, algorithm="gp-doa", sources=(
        SourceEstimate(7, (2.0, 3.0, 0.0), (0.04, 0, 0, 0, 0.04, 0, 0, 0, 0), ("a", "b"), 2, 0.01, 1.0),))
    try:
        with running(cfg, ros2.run):
            graph = _wait_graph(client, 5, {("MP", "/doanet/markers"), ("MP", "/doanet/sources"),
                                            ("MP", "/doanet/source_pose"), ("MP", "/tf"), ("MS", "/odom")})
            [node] = {n for n, ep in graph if ep is None}
            assert (node.name, node.namespace, node.enclave) == ("doanet_bridge", "/", "/")
            [markers_ep] = [ep for _, ep in graph if ep is not None and ep.topic == "/doanet/markers"]
            assert markers_ep.ros_type == rt.MARKER_ARRAY and markers_ep.type_hash == rt.type_hash(rt.MARKER_ARRAY)
            sample = _put_until_received(client, keys.sources("lab"), lambda: encode(est), received)
            _wait_graph(client, 5, {("MP", "/doanet/tracks/track_7")})  # the track's own topic appears,
            _wait_graph(client, 5, {("MP", "/doanet/markers")},  # and goes once the track is idle for 0.5 s
                        absent={("MP", "/doanet/tracks/track_7")})
    finally:
        sub.undeclare()
    topic_key, payload, attachment = sample
    parsed = parse_topic_key(topic_key)
    assert (parsed.domain_id, parsed.topic, parsed.ros_type) == (5, "/doanet/markers", rt.MARKER_ARRAY)
    assert attachment is not None
    att = decode_attachment(attachment)
    assert att.sequence_number >= 1 and abs(att.source_timestamp_ns - time.time_ns()) < 60e9
    assert att.source_gid == entity_gid(endpoint_token(node, markers_ep))  # the gid rmw_zenoh derives
    msg = rt.deserialize(payload, parsed.ros_type)
    sphere = next(m for m in msg.markers if m.ns == ob.NS_SOURCE)
    assert sphere.id == 7 and (sphere.pose.position.x, sphere.pose.position.y) == (2.0, 3.0)
    assert sphere.header.frame_id == "map"


def _put_until_received(client: zenoh.Session, key: str, payload: Callable[[], bytes], received: queue.Queue[Any],
                        attachment: Callable[[], bytes] | None = None) -> Any:
    """Publish until something arrives (routes take a moment to form after the tokens appear)."""
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        client.put(key, payload(), attachment=None if attachment is None else attachment())
        try:
            return received.get(timeout=0.3)
        except queue.Empty:
            pass
    raise AssertionError(f"nothing came back for samples put on {key}")


def test_a_ros2_odometry_comes_out_of_the_pose_agent_as_a_sensor_pose(router_endpoint: str,
                                                                     client: zenoh.Session) -> None:
    bridge_cfg = ros2.Ros2Config(connect=(router_endpoint,), pose_in="odom", robot_id="robot1")
    agent_cfg = pose_agent.PoseAgentConfig(connect=(router_endpoint,), source="slam", robot_id="robot1",
                                           sensor_ids=("arr",), extrinsic="0.5 0 0.3 0 0 0", rate_hz=50.0)
    poses: queue.Queue[SensorPose] = queue.Queue()
    sub = client.declare_subscriber(keys.pose("lab", "arr"),
                                    lambda s: poses.put(decode(s.payload.to_bytes(), SensorPose)))
    odom_key = f"0/odom/nav_msgs::msg::dds_::Odometry_/{rt.type_hash(rt.ODOMETRY)}"
    gid = entity_gid("@ros2_lv/0/test/0/1/MP/%/%/robot/%odom")
    seq = iter(range(1, 10**6))
    yaw = math.pi / 2

    def odometry() -> bytes:
        pose = ob.ros_pose((1.0, 2.0, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
        cov = np.diag([0.04, 0.01, 1e6, 1e6, 1e6, 0.0025]).reshape(36)
        return rt.serialize(rt.default(rt.ODOMETRY, header=ob.header(time.time_ns() - 1_000_000, "map"),
                                       child_frame_id="base_link", pose=rt.default(
                                           "geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=cov)))

    try:
        with running(bridge_cfg, ros2.run), running(agent_cfg, pose_agent.run):
            _wait_graph(client, 0, {("MS", "/odom")})
            got = _put_until_received(client, odom_key, odometry, poses,
                                      lambda: encode_attachment(Attachment(next(seq), time.time_ns(), gid)))
    finally:
        sub.undeclare()
    assert got.source == "slam" and got.sensor_id == "arr"
    assert np.allclose(got.position_m, (1.0, 2.5, 0.3), atol=1e-9)  # base (1, 2) facing +y, array 0.5 m ahead
    assert np.isclose(2 * math.atan2(got.orientation_xyzw[2], got.orientation_xyzw[3]), yaw)
    assert got.position_sigma_m == pytest.approx(math.hypot(0.2, 0.5 * 0.05))  # lever arm times yaw sigma
    assert got.yaw_sigma_rad == pytest.approx(0.05)

