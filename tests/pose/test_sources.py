"""Frame sources and the checkerboard source: bad frames and lost boards are reported, never published."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from doanet.common.config import ConfigError, load_config
from doanet.common.scene import load_scene
from doanet.services.pose_agent.board_source import CheckerboardSource
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB
from doanet.services.pose_agent.frames import FolderFrames, Frame, FrameError, FrameSourceError, VideoFrames
from doanet.services.pose_agent.render import RenderNoise, render_board
from doanet.services.pose_agent.service import PoseAgent, PoseAgentConfig, make_source
from tests.pose.helpers import BOARD, CAMERA, T_WORLD_BOARD, camera_of, sensor_facing_board

REPO = Path(__file__).parents[2]
TRUTH = sensor_facing_board(1.6, 5.0, 3.0)


def _board_image() -> np.ndarray:
    return render_board(BOARD, CAMERA, camera_of(TRUTH).inverse().compose(T_WORLD_BOARD), RenderNoise(),
                        np.random.default_rng(0))


class ListFrames:
    description = "test frames"

    def __init__(self, images: list[np.ndarray | None]) -> None:
        self._images = images

    def read(self, t_ns: int) -> Frame | None:
        image = self._images.pop(0) if self._images else None
        if isinstance(image, str):
            raise FrameError(image)
        return None if image is None else Frame(123, image)

    def close(self) -> None:
        pass


def test_board_lost_is_said_once_and_nothing_is_published(caplog: pytest.LogCaptureFixture) -> None:
    blank = np.full((480, 640), 128, np.uint8)
    frames = ListFrames([_board_image(), blank, blank, "corrupt.png cannot be decoded", _board_image()])
    source = CheckerboardSource(frames, BOARD, CAMERA, T_WORLD_BOARD, {"kinect": HARK_TO_RGB})
    agent = PoseAgent(source, source._counters)
    with caplog.at_level(logging.INFO):
        got = [agent.tick(1000 + k) for k in range(5)]
    assert [len(g) for g in got] == [1, 0, 0, 0, 1]
    assert got[0][0].t_ns == 123 and got[0][0].source == "checkerboard"
    assert math.dist(got[0][0].position_m, TRUTH.position_m) < 0.01
    lost = [r for r in caplog.records if "board lost" in r.getMessage()]
    assert len(lost) == 1 and "no 9x6 checkerboard" in lost[0].getMessage()
    assert sum("board found" in r.getMessage() for r in caplog.records) == 2
    assert source.tracking is True and source._counters.rejected("bad_frame") == 1


def test_folder_frames_skip_a_corrupt_image_with_a_clear_error(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "1700000000.5.png"), _board_image())
    (tmp_path / "1700000001.png").write_bytes(b"not a png")
    frames = FolderFrames(tmp_path)
    first = frames.read(0)
    assert first is not None and first.t_ns == 1_700_000_000_500_000_000
    with pytest.raises(FrameError, match="cannot be decoded"):
        frames.read(0)
    assert frames.read(0) is None


def test_missing_cameras_and_folders_say_what_to_check(tmp_path: Path) -> None:
    with pytest.raises(FrameSourceError, match="cannot open camera 97: check that it is plugged in"):
        VideoFrames(97)
    with pytest.raises(FrameSourceError, match="no such file"):
        VideoFrames(str(tmp_path / "nope.mp4"))
    with pytest.raises(FrameSourceError, match="has no images"):
        FolderFrames(tmp_path)


def _cfg(**overrides: object) -> PoseAgentConfig:
    return load_config(PoseAgentConfig, env={}, overrides=overrides)


def test_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"'board'.*half turn"):
        _cfg(source="checkerboard", board="8x6")
    with pytest.raises(ConfigError, match="'extrinsic'"):
        _cfg(source="checkerboard", extrinsic="1 2")
    with pytest.raises(ConfigError, match="'board_pose'"):
        _cfg(source="checkerboard", board_pose="1 2 3")
    with pytest.raises(ConfigError, match="'camera': a real camera needs"):
        make_source(_cfg(source="checkerboard", frames="0", sensor_ids=["k"]))
    with pytest.raises(ConfigError, match="'frames': cannot open camera 97"):
        make_source(_cfg(source="checkerboard", frames="97", sensor_ids=["k"],
                         camera=str(REPO / "deploy" / "cameras" / "kinect_rgb_640x480.yaml")))
    with pytest.raises(ConfigError, match=r"'camera': camera file .* does not exist"):
        make_source(_cfg(source="checkerboard", frames="0", sensor_ids=["k"], camera="/nope.yaml"))
    with pytest.raises(ConfigError, match=r"'tum_file'.*does not exist"):
        make_source(_cfg(source="tum", tum_file="/nope.tum", sensor_ids=["k"]))


def test_the_simulated_checkerboard_agent_recovers_the_scene_truth() -> None:
    cfg = load_config(PoseAgentConfig, env={}, overrides={
        "robot_id": "cart", "source": "checkerboard", "frames": "sim", "seed": 1,
        "scene": str(REPO / "deploy" / "poses" / "calibration_scene.toml"), "board_pose": "0 0 1.5 -90"})
    source = make_source(cfg)
    scene = load_scene(cfg.scene)
    t_ns = 500_000_000  # the cart holds still at its first stop
    [m] = source.poses(t_ns)
    assert m.sensor_id == "kinect" and m.t_ns == t_ns
    truth = scene.sensor_pose("kinect", t_ns)
    assert math.dist(m.pose.position_m, truth.position_m) < 0.01
    assert abs(math.degrees(m.pose.yaw_rad - truth.yaw_rad)) < 0.3
