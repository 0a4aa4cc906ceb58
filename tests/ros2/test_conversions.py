"""doanet <-> ROS 2 messages: CDR round trips through rosbags for every type the bridge writes and reads."""

from __future__ import annotations

import logging
import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimate, SourceEstimates
from doanet.services import cli
from doanet.services.ros2 import inbound
from doanet.services.ros2 import outbound as ob
from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2.bridge import PoseInput, Ros2Bridge, Topics

T_NS = 1_765_000_001_250_000_000
COV = (0.04, 0.01, 0.0, 0.01, 0.09, 0.0, 0.0, 0.0, 0.0)


def _estimates(*track_ids: int) -> SourceEstimates:
    return SourceEstimates(site="lab", seq=1, t_ns=T_NS, dims=2, algorithm="gp-doa", sources=tuple(
        SourceEstimate(track_id=k, position_m=(1.0 + k, 2.0, 0.0), covariance_m2=COV, sensor_ids=("a", "b"),
                       n_sensors=2, residual_rms_rad=0.01, score=1.0) for k in track_ids))


def _round_trip(message: Any) -> Any:
    data = rt.serialize(message)
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation, as rmw_zenoh sends it
    return rt.deserialize(data, message.__msgtype__)


def test_estimates_become_pose_array_and_poses_with_covariance_that_round_trip() -> None:
    est = _estimates(3, 4)
    back = _round_trip(ob.pose_array(est, "map"))
    assert back.header.frame_id == "map"
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1765000001, 250000000)
    assert [(p.position.x, p.position.y, p.orientation.w) for p in back.poses] == [(4.0, 2.0, 1.0), (5.0, 2.0, 1.0)]
    msgs = ob.poses_with_covariance(est, "map")
    assert len(msgs) == 2
    cov = np.asarray(_round_trip(msgs[0]).pose.covariance).reshape(6, 6)
    assert np.allclose(cov[:3, :3], np.reshape(COV, (3, 3))) and not np.any(cov[3:, :]) and not np.any(cov[:, 3:])


def test_sensor_poses_go_on_tf_as_map_to_sensor() -> None:
    pose = SensorPose(sensor_id="kinect1", seq=1, t_ns=T_NS, position_m=(1.0, 2.0, 0.5),
                      orientation_xyzw=(0.0, 0.0, math.sin(0.4), math.cos(0.4)))
    back = _round_trip(ob.tf_message([pose], "map", "doanet_"))
    tf = back.transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("map", "doanet_kinect1")
    assert (tf.transform.translation.x, tf.transform.translation.z) == (1.0, 0.5)
    assert tf.transform.rotation.z == pytest.approx(math.sin(0.4))


def test_markers_draw_each_track_and_delete_tracks_that_ended() -> None:
    maker = ob.MarkerMaker("map", lifetime_s=1.5)
    first = _round_trip(maker.estimates(_estimates(1, 2)))
    assert sorted((m.ns, m.id, m.type, m.action) for m in first.markers) == sorted(
        (ns, k, kind, ob.ADD) for k in (1, 2)
        for ns, kind in ((ob.NS_SOURCE, ob.SPHERE), (ob.NS_COVARIANCE, ob.SPHERE), (ob.NS_LABEL, ob.TEXT)))
    label = next(m for m in first.markers if m.ns == ob.NS_LABEL and m.id == 2)
    assert label.text == "track 2" and (label.lifetime.sec, label.lifetime.nanosec) == (1, 500_000_000)
    second = maker.estimates(_estimates(2))
    deleted = {(m.ns, m.id) for m in second.markers if m.action == ob.DELETE}
    assert deleted == {(ob.NS_SOURCE, 1), (ob.NS_COVARIANCE, 1), (ob.NS_LABEL, 1)}


def test_bearing_rays_start_at_the_sensor_and_point_along_the_doa() -> None:
    pose = SensorPose(sensor_id="s", seq=1, t_ns=T_NS, position_m=(1.0, 2.0, 0.0),
                      orientation_xyzw=(0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)))  # facing +y
    frame = DoaFrame(sensor_id="s", seq=1, t_ns=T_NS, detections=(Detection(0.0), Detection(math.pi / 2)),
                     sigma_rad=0.05)
    ray = _round_trip(ob.MarkerMaker(ray_length_m=5.0).bearings(frame, pose)).markers[0]
    ends = [(p.x, p.y, p.z) for p in ray.points]
    assert ray.type == ob.LINE_LIST and len(ends) == 4
    assert np.allclose(ends, [(1, 2, 0), (1, 7, 0), (1, 2, 0), (-4, 2, 0)], atol=1e-9)
    silent = DoaFrame(sensor_id="s", seq=2, t_ns=T_NS, detections=(), sigma_rad=0.05)
    assert ob.MarkerMaker().bearings(silent, pose).markers[0].action == ob.DELETE


def _odometry(x: float, yaw: float, frame: str = "map", cov_diag: tuple[float, ...] = (0.01, 0.04, 1e6, 1e6, 1e6,
                                                                                         0.0025)) -> Any:
    covariance = np.diag(cov_diag).reshape(36)
    pose = ob.ros_pose((x, 1.0, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
    return rt.default(rt.ODOMETRY, header=ob.header(T_NS, frame), child_frame_id="base_link",
                      pose=rt.default("geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=covariance))


def test_odometry_round_trips_and_gives_the_pose_with_sigmas() -> None:
    back = _round_trip(_odometry(2.0, 0.5))
    robot = inbound.from_odometry(back)
    assert robot.t_ns == T_NS and robot.frame_id == "map"
    assert robot.pose.position_m == (2.0, 1.0, 0.0) and robot.pose.yaw_rad == pytest.approx(0.5)
    assert robot.position_sigma_m == pytest.approx(0.2)  # the larger of sqrt(0.01), sqrt(0.04); z ignored
    assert robot.yaw_sigma_rad == pytest.approx(0.05)


def test_pose_with_covariance_round_trips_and_unknown_covariance_leaves_sigmas_to_the_agent() -> None:
    msg = rt.default(rt.POSE_COV_STAMPED, header=ob.header(T_NS, "map"),
                     pose=rt.default("geometry_msgs/msg/PoseWithCovariance", pose=ob.ros_pose((3.0, 4.0, 0.0))))
    robot = inbound.from_pose_with_covariance(_round_trip(msg))
    assert robot.pose.position_m == (3.0, 4.0, 0.0) and robot.position_sigma_m is None and robot.yaw_sigma_rad is None
    assert inbound.sigmas(np.diag([-1.0, 1, 1, 1, 1, 1]).reshape(36)) == (None, None)


def _tf(parent: str, child: str, x: float, yaw: float, t_ns: int = T_NS) -> Any:
    transform = rt.default("geometry_msgs/msg/Transform",
                           translation=rt.default("geometry_msgs/msg/Vector3", x=x, y=0.0, z=0.0),
                           rotation=rt.default("geometry_msgs/msg/Quaternion", z=math.sin(yaw / 2),
                                               w=math.cos(yaw / 2)))
    return rt.default(rt.TRANSFORM_STAMPED, header=ob.header(t_ns, parent), child_frame_id=child, transform=transform)


def test_tf_chains_map_odom_base_link_into_one_pose() -> None:
    tree = inbound.TfTree("map", "base_link")
    assert tree.push(_round_trip(rt.default(rt.TF_MESSAGE, transforms=[_tf("odom", "base_link", 1.0, 0.0)]))) == []
    both = rt.default(rt.TF_MESSAGE, transforms=[_tf("map", "odom", 2.0, math.pi / 2, T_NS + 5),
                                                 _tf("base_link", "laser", 0.1, 0.0)])
    [robot] = tree.push(_round_trip(both))  # the laser edge is off the chain: no second pose
    assert robot.frame_id == "map" and robot.t_ns == T_NS + 5
    assert np.allclose(robot.pose.position_m, (2.0, 1.0, 0.0)) and robot.pose.yaw_rad == pytest.approx(math.pi / 2)


def _bridge(kind: str = "odom") -> tuple[Ros2Bridge, Counters]:
    counters = Counters(logging.getLogger("test.ros2"))
    return Ros2Bridge(Topics(), PoseInput(kind, "robot1"), counters), counters


def test_the_bridge_turns_doanet_samples_into_cdr_on_its_topics() -> None:
    bridge, counters = _bridge()
    out = bridge.on_doanet("sources", "doanet/lab/sources", encode(_estimates(1)))
    assert [topic for topic, _ in out] == ["/doanet/markers", "/doanet/sources", "/doanet/source_pose",
                                           "/doanet/tracks/track_1"]
    assert out[2][1] == out[3][1]  # the same PoseWithCovarianceStamped, on the track's own topic too
    assert len(rt.deserialize(out[0][1], rt.MARKER_ARRAY).markers) == 3
    frame = DoaFrame(sensor_id="s", seq=1, t_ns=T_NS, detections=(Detection(0.3),), sigma_rad=0.05)
    assert bridge.on_doanet("doa", "doanet/lab/doa/s", encode(frame)) == []  # no pose yet
    pose = SensorPose(sensor_id="s", seq=1, t_ns=T_NS, position_m=(0.0, 0.0, 0.0), orientation_xyzw=(0, 0, 0, 1))
    assert [t for t, _ in bridge.on_doanet("pose", "doanet/lab/pose/s", encode(pose))] == ["/tf"]
    rays = bridge.on_doanet("doa", "doanet/lab/doa/s", encode(frame))
    assert [t for t, _ in rays] == ["/doanet/markers"]
    assert bridge.on_doanet("sources", "doanet/lab/sources", b"\xc1junk") == []
    rejected = counters.snapshot()["rejected"]
    assert counters.get("bearings_without_pose") == 1 and isinstance(rejected, dict)
    assert sum(rejected.values()) == 1  # the junk payload, counted once


def test_the_bridge_feeds_the_slam_stream_and_drops_bad_ros_input() -> None:
    bridge, counters = _bridge("odom")
    [msg] = bridge.on_ros("0/odom/x", rt.serialize(_odometry(2.0, 0.5)))
    assert (msg.sensor_id, msg.source, msg.t_ns, msg.position_m) == ("robot1", "slam", T_NS, (2.0, 1.0, 0.0))
    assert msg.position_sigma_m == pytest.approx(0.2) and msg.yaw_sigma_rad == pytest.approx(0.05)
    assert bridge.on_ros("0/odom/x", rt.serialize(_odometry(2.0, 0.5, frame="odom"))) == []
    assert bridge.on_ros("0/odom/x", b"\x00\x01\x00\x00\x01") == []
    assert counters.rejected("ros2_wrong_frame") == 1 and counters.rejected("ros2_malformed") == 1


def test_the_bridge_reads_the_robot_pose_from_tf_with_a_configured_parent() -> None:
    counters = Counters(logging.getLogger("test.ros2"))
    bridge = Ros2Bridge(Topics(), PoseInput("tf", "robot1", tf_parent="odom", tf_child="base_footprint"), counters)
    tf = rt.default(rt.TF_MESSAGE, transforms=[_tf("odom", "base_footprint", 3.0, 0.25), _tf("map", "odom", 1.0, 0)])
    [msg] = bridge.on_ros("0/tf/x", rt.serialize(tf))  # map -> odom is not on the chain
    assert msg.position_m == (3.0, 0.0, 0.0) and msg.position_sigma_m is None and msg.yaw_sigma_rad is None
    assert Pose(msg.position_m, msg.orientation_xyzw).yaw_rad == pytest.approx(0.25)


def test_the_pure_modules_do_not_import_zenoh() -> None:
    code = ("import sys; import doanet.services.ros2.bridge, doanet.services.ros2.rmw, "
            "doanet.services.ros2.attachment; print('zenoh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "False"


def test_bad_settings_stop_start_up_naming_the_key(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["ros2", "--pose-in", "gps"]) == 2
    assert "'pose_in'" in capsys.readouterr().err
    assert cli.main(["ros2", "--markers-topic", "markers"]) == 2
    assert "'markers_topic'" in capsys.readouterr().err
    assert cli.main(["ros2", "--sources-topic", "/doanet/markers"]) == 2
    assert "must differ" in capsys.readouterr().err
    assert cli.main(["ros2", "--pose-in", "pose", "--pose-topic", "/doanet/source_pose"]) == 2
    assert "own output topics" in capsys.readouterr().err
