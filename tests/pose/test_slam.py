"""TUM replay and the SLAM stream: measured poses only, each once, never ahead of the tick."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.messages import SensorPose
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB
from doanet.services.pose_agent.service import PoseAgent
from doanet.services.pose_agent.slam import SlamStreamSource, TumReplaySource, load_tum
from doanet.services.runtime import Envelope

TUM = """# timestamp tx ty tz qx qy qz qw
1305031102.175304 1.0 2.0 1.5 0 0 0 1
1305031102.211214 1.1 2.0 1.5 0 0 0.7071068 0.7071068

1305031102.243211 1.2 2.0 1.5 0 0 1 0  # a comment
"""
IDENTITY = {"s": Pose((0.0, 0.0, 0.0))}


def _tum(tmp_path: Path, text: str = TUM) -> Path:
    path = tmp_path / "traj.tum"
    path.write_text(text)
    return path


def test_tum_files_parse_with_comments_and_blank_lines(tmp_path: Path) -> None:
    traj = load_tum(_tum(tmp_path))
    assert [s.t_ns for s in traj] == [1305031102175304000, 1305031102211214000, 1305031102243211000]
    assert traj[1].pose.yaw_rad == pytest.approx(np.pi / 2, abs=1e-6)


@pytest.mark.parametrize(("text", "message"), [
    ("1 2 3\n", r"traj.tum:1: expected 8 values"), ("1 0 0 0 0 0 0 1\nx 0 0 0 0 0 0 1\n", r":2: not all values"),
    ("1 0 0 0 0 0 0 0\n", "zero quaternion"), ("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", "must not decrease"),
    ("# nothing\n", "has no poses"),
])
def test_bad_tum_files_name_the_line(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load_tum(_tum(tmp_path, text))


def test_replay_publishes_each_pose_when_due_and_never_ahead(tmp_path: Path) -> None:
    traj = load_tum(_tum(tmp_path))
    src = TumReplaySource(traj, IDENTITY, start_ns=1000, position_sigma_m=0.01, yaw_sigma_rad=0.02)
    assert [m.t_ns for m in src.poses(1000)] == [1000]
    assert src.poses(1000 + 35_000_000) == []  # the second pose is due at +35.91 ms
    out = src.poses(1000 + 70_000_000)
    assert [m.t_ns for m in out] == [1000 + 35_910_000, 1000 + 67_907_000]  # file offsets, exactly
    assert out[1].pose.position_m == (1.2, 2.0, 1.5) and src.ended and src.poses(10**12) == []


def test_replay_with_file_stamps_and_a_kinect_extrinsic(tmp_path: Path) -> None:
    traj = load_tum(_tum(tmp_path))
    src = TumReplaySource(traj, {"k": HARK_TO_RGB}, 0, 0.0, 0.0, speed=2.0, rebase=False)
    [m] = src.poses(0)
    assert m.t_ns == traj[0].t_ns
    assert m.pose == traj[0].pose.compose(HARK_TO_RGB)


def test_replay_loops(tmp_path: Path) -> None:
    src = TumReplaySource(load_tum(_tum(tmp_path)), IDENTITY, 0, 0.0, 0.0, loop=True)
    stamps = [m.t_ns for m in src.poses(200_000_000)]
    assert len(stamps) > 3 and stamps == sorted(stamps) and not src.ended


def _slam(t_ns: int, x: float, sigma: float | None = None) -> SensorPose:
    return SensorPose("rover", 1, t_ns, (x, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), position_sigma_m=sigma)


def test_slam_stream_publishes_pushed_poses_once_and_not_before_their_time() -> None:
    src = SlamStreamSource({"s": Pose((0.1, 0.0, 1.0))}, 0.05, 0.01, timeout_s=1.0)
    assert src.push(_slam(100, 1.0), 100) and src.push(_slam(300, 2.0, sigma=0.2), 300)
    assert not src.push(_slam(200, 9.0), 301)  # out of order
    [m] = src.poses(200)
    assert m.t_ns == 100 and m.pose.position_m == (1.1, 0.0, 1.0)
    assert m.position_sigma_m == pytest.approx(np.hypot(0.05, 0.1 * 0.01))
    [m] = src.poses(400)
    assert m.t_ns == 300 and m.position_sigma_m == pytest.approx(np.hypot(0.2, 0.1 * 0.01))
    assert src.poses(500) == [] and not src.lost
    assert src.poses(300 + 2_000_000_000) == [] and src.lost


def test_pose_agent_feeds_slam_samples_and_counts_bad_ones() -> None:
    counters = Counters(logging.getLogger("test"))
    agent = PoseAgent(SlamStreamSource(IDENTITY, 0.05, 0.01, 1.0), counters)
    agent.on_slam(Envelope("slam", "doanet/lab/slam/rover", encode(_slam(50, 3.0)), 60))
    agent.on_slam(Envelope("slam", "doanet/lab/slam/rover", b"\x00garbage", 70))
    [msg] = agent.tick(100)
    assert msg.t_ns == 50 and msg.source == "slam" and msg.position_m == (3.0, 0.0, 0.0)
    assert sum(counters.snapshot().get("rejected", {}).values()) == 1  # type: ignore[union-attr]
