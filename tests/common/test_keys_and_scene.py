import math
from pathlib import Path

import numpy as np
import pytest

from doanet.common import keys
from doanet.common.config import ConfigError
from doanet.common.scene import load_scene
from tests.paths import REPO_ROOT

DEFAULT = REPO_ROOT / "deploy" / "scenes" / "default.toml"


def test_keys() -> None:
    assert keys.doa("lab", "kinect-1") == "doanet/lab/doa/kinect-1"
    assert keys.doa("lab") == "doanet/lab/doa/*"
    assert keys.pose("lab", "k") == "doanet/lab/pose/k"
    assert keys.sources("lab") == "doanet/lab/sources"
    assert keys.alive("lab", "fusion", "f1") == "doanet/lab/alive/fusion/f1"
    assert keys.status("lab", "fusion", "f1") == "doanet/lab/status/fusion/f1"
    assert keys.status("lab", "**") == "doanet/lab/status/**" and keys.alive("lab", "**") == "doanet/lab/alive/**"
    assert keys.alive("lab", "fusion") == "doanet/lab/alive/fusion/*"
    assert keys.last_chunk("doanet/lab/doa/kinect-1") == "kinect-1"
    for bad in ("a/b", "**", "", "x$y", "a b"):
        with pytest.raises(ValueError, match="not a valid id"):
            keys.doa("lab", bad)


def test_default_scene_matches_the_issue() -> None:
    scene = load_scene(DEFAULT)
    assert scene.room_m[:2] == (6.0, 5.0)
    assert len(scene.robots) == 3 and len(scene.sources) == 1
    fixed = [r for r in scene.robots if len(r.trajectory.waypoints) == 1]
    moving = [r for r in scene.robots if len(r.trajectory.waypoints) > 1]
    assert len(fixed) == 2 and len(moving) == 1
    rover = moving[0]
    speeds = [np.linalg.norm(rover.pose_at(t + 0.1).position_m[:2] - np.array(rover.pose_at(t).position_m[:2])) / 0.1
              for t in np.arange(0.0, 17.8, 0.5)]
    assert 0.5 <= float(np.median(speeds)) <= 1.5  # walking speed
    for s in scene.robots[0].sensors:
        assert s.sigma_rad == pytest.approx(math.radians(5.0))
    spots = {tuple(np.round(scene.active_sources(int(t * 1e9))[0][1], 3)) for t in (1.0, 7.0, 13.0)}
    assert len(spots) == 3
    assert scene.active_sources(int(5.5e9)) == []  # silent while it moves


def test_scene_time_loops_from_the_epoch() -> None:
    scene = load_scene(DEFAULT, epoch_ns=10**18)
    assert scene.scene_time(10**18 + int(19e9)) == pytest.approx(1.0)
    pose = scene.sensor_pose("rover-kinect", 10**18)
    # robot at (1.0, 4.6, 0) facing -y; the array sits 0.1 m ahead of it and 1 m up
    assert pose.position_m == pytest.approx((1.0, 4.5, 1.0))
    assert pose.yaw_rad == pytest.approx(-math.pi / 2)


def test_bad_scenes_name_the_problem(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('room_m = [6, 5]\n[[robots]]\nid = "a/b"\nposition_m = [0, 0]\n')
    with pytest.raises(ConfigError, match=r"robots\.id"):
        load_scene(f)
    f.write_text("period_s = 3\n")
    with pytest.raises(ConfigError, match="room_m"):
        load_scene(f)
    with pytest.raises(ConfigError, match="does not exist"):
        load_scene(tmp_path / "none.toml")
    scene = load_scene(DEFAULT)
    with pytest.raises(ConfigError, match="not in scene"):
        scene.sensor("ghost")


def test_a_source_plays_an_audio_file_beside_the_scene(tmp_path: Path) -> None:
    import soundfile as sf

    from doanet.common.acoustics import make_signal

    ramp = np.linspace(-0.5, 0.5, 800)
    sf.write(tmp_path / "voice.wav", ramp, 8000)
    scene_text = ('room_m = [5, 4, 3]\n[[sources]]\nid = "talker"\nposition_m = [1, 1, 1]\nsignal = "SIGNAL"\n'
                  '[[robots]]\nid = "r"\nposition_m = [2, 2, 1]\n')
    (tmp_path / "s.toml").write_text(scene_text.replace("SIGNAL", "voice.wav"))
    signal = load_scene(tmp_path / "s.toml").sources[0].signal
    assert signal == str((tmp_path / "voice.wav").resolve())
    dry = make_signal(signal, 16000, 0.25, np.random.default_rng(0))  # 0.1 s file, resampled, looped
    assert dry.shape == (4000,)
    np.testing.assert_allclose(dry[:1600], dry[1600:3200])
    for value, message in (("missing.wav", "audio file .* does not exist"), ("whistle", "give one of noise")):
        (tmp_path / "s.toml").write_text(scene_text.replace("SIGNAL", value))
        with pytest.raises(ConfigError, match=f"sources.signal of 'talker'.*{message}"):
            load_scene(tmp_path / "s.toml")
