"""Intrinsics YAML: both standard layouts load; missing or broken fields are named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from doanet.services.pose_agent.camera import CameraFileError, kinect_rgb_camera, load_camera, save_camera

ROS_YAML = """image_width: 640
image_height: 480
camera_name: rgb
camera_matrix:
  rows: 3
  cols: 3
  data: [520.0, 0.0, 320.0, 0.0, 521.0, 240.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1, -0.2, 0.001, 0.002, 0.0]
"""


def test_opencv_filestorage_yaml_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "cam.yaml"
    save_camera(kinect_rgb_camera(), path)
    assert path.read_text().startswith("%YAML:1.0")
    cam = load_camera(path)
    assert cam.size_px == (640, 480)
    np.testing.assert_allclose(cam.matrix, kinect_rgb_camera().matrix)


def test_the_example_camera_file_loads() -> None:
    cam = load_camera(Path(__file__).parents[2] / "deploy" / "cameras" / "kinect_rgb_640x480.yaml")
    assert cam.focal_px == 525.0


def test_ros_camera_info_yaml_loads(tmp_path: Path) -> None:
    path = tmp_path / "ros.yaml"
    path.write_text(ROS_YAML)
    cam = load_camera(path)
    assert cam.matrix[1, 1] == 521.0 and cam.distortion[1] == -0.2 and cam.size_px == (640, 480)


@pytest.mark.parametrize(("text", "message"), [
    ("image_width: 640\nimage_height: 480\n", r"lacks \['camera_matrix', 'distortion_coefficients'\]"),
    (ROS_YAML.replace("image_height: 480\n", ""), r"lacks \['image_height'\]"),
    (ROS_YAML.replace("data: [520.0, 0.0, 320.0, 0.0, 521.0, 240.0, 0.0, 0.0, 1.0]", "data: [1, 2]"),
     "camera_matrix is malformed"),
    (ROS_YAML.replace("cols: 5\n  data: [0.1, -0.2, 0.001, 0.002, 0.0]", "cols: 3\n  data: [0, 0, 0]"),
     "4, 5, 8, 12 or 14 values"),
    (ROS_YAML.replace("image_width: 640", "image_width: -1"), "image_width must be a positive integer"),
    ("camera_matrix: [unclosed\n", "not a valid OpenCV/ROS YAML"),
])
def test_broken_files_name_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(CameraFileError, match=message):
        load_camera(path)


def test_a_missing_file_says_so(tmp_path: Path) -> None:
    with pytest.raises(CameraFileError, match="does not exist"):
        load_camera(tmp_path / "nope.yaml")
