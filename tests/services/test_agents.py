import logging
import math

import numpy as np
import pytest

from doanet.common.config import ConfigError, load_config
from doanet.common.counters import Counters
from doanet.common.geometry import Pose, bearing_to_world_ray, wrap_angle
from doanet.common.scene import load_scene
from doanet.services.doa_agent.bearings import BearingSimulator, fold_front
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.doa_agent.detectors import sensor_and_array
from doanet.services.doa_agent.service import DoaAgent
from doanet.services.pose_agent.service import PoseAgent, PoseAgentConfig, make_source
from doanet.services.pose_agent.sources import SceneSource
from doanet.services.sim.config import DEFAULT_SCENE

SCENE = load_scene(DEFAULT_SCENE)
T_SOUNDING = int(2.0e9)  # the speaker holds still and sounds at scene time 2 s


def _counters() -> Counters:
    return Counters(logging.getLogger("test"))


def test_pose_agent_publishes_true_scene_poses_without_noise() -> None:
    agent = PoseAgent(SceneSource(SCENE, "rover", 0.0, 0.0), _counters())
    msgs = agent.tick(T_SOUNDING)
    assert [m.sensor_id for m in msgs] == ["rover-kinect"]
    truth = SCENE.sensor_pose("rover-kinect", T_SOUNDING)
    assert msgs[0].position_m == pytest.approx(truth.position_m)
    assert msgs[0].orientation_xyzw == pytest.approx(truth.orientation_xyzw)
    assert msgs[0].source == "sim" and msgs[0].seq == 1 and agent.tick(T_SOUNDING)[0].seq == 2


def test_pose_noise_has_the_configured_sigma() -> None:
    source = SceneSource(SCENE, "kinect-sw", 0.05, math.radians(2.0), seed=1)
    samples = [source.poses(T_SOUNDING)[0] for _ in range(2000)]
    xs = np.array([s.pose.position_m[0] for s in samples])
    yaws = np.array([s.pose.yaw_rad for s in samples])
    assert np.std(xs) == pytest.approx(0.05, rel=0.1)
    assert np.std(wrap_angle(yaws - math.radians(40.0))) == pytest.approx(math.radians(2.0), rel=0.1)
    assert samples[0].position_sigma_m == 0.05


def test_bearings_point_at_the_source() -> None:
    sim = BearingSimulator(SCENE, "kinect-sw", 1e-9, "front_back", seed=0)
    [det] = sim.detect(T_SOUNDING)
    origin, direction = bearing_to_world_ray(SCENE.sensor_pose("kinect-sw", T_SOUNDING), det.azimuth_rad)
    [(_, source)] = SCENE.active_sources(T_SOUNDING)
    to_source = (source - origin)[:2] / np.linalg.norm((source - origin)[:2])
    assert np.dot(direction[:2], to_source) == pytest.approx(1.0, abs=1e-9)


def test_bearing_noise_and_missed_detections() -> None:
    sim = BearingSimulator(SCENE, "kinect-se", math.radians(5.0), "front_back", detection_prob=0.7, seed=3)
    exact = BearingSimulator(SCENE, "kinect-se", 1e-12, seed=0).detect(T_SOUNDING)[0].azimuth_rad
    dets = [sim.detect(T_SOUNDING) for _ in range(3000)]
    assert np.mean([len(d) for d in dets]) == pytest.approx(0.7, abs=0.03)
    errs = wrap_angle(np.array([d[0].azimuth_rad for d in dets if d]) - exact)
    assert np.std(errs) == pytest.approx(math.radians(5.0), rel=0.08)
    assert sim.detect(int(5.5e9)) == ()  # the speaker is moving, silent


def test_linear_array_folds_behind_to_front() -> None:
    assert fold_front(math.radians(170)) == pytest.approx(math.radians(10))
    assert fold_front(math.radians(-100)) == pytest.approx(math.radians(-80))
    assert fold_front(0.3) == 0.3


def test_doa_agent_numbers_frames_and_carries_sigma() -> None:
    cfg = load_config(DoaAgentConfig, env={"DOANET_SCENE": str(DEFAULT_SCENE), "DOANET_SENSOR_ID": "kinect-sw"})
    sensor, array, _ = sensor_and_array(cfg)
    assert array.name == "kinect" and sensor.ambiguity == "front_back"  # a Kinect is a linear array
    assert sensor.sigma_rad == pytest.approx(math.radians(5.0))  # the scene's sigma
    agent = DoaAgent(sensor, _counters())
    a, b = agent.frame(T_SOUNDING, ()), agent.frame(T_SOUNDING + 100_000_000, ())
    assert (a.seq, b.seq) == (1, 2) and a.sigma_rad == sensor.sigma_rad and a.ambiguity == "front_back"


@pytest.mark.parametrize("cls,env,key", [
    (DoaAgentConfig, {"DOANET_SCENE": ""}, "scene"),
    (DoaAgentConfig, {"DOANET_SCENE": "x.toml", "DOANET_RATE_HZ": "0"}, "rate_hz"),
    (PoseAgentConfig, {"DOANET_SOURCE": "gps"}, "source"),
    (PoseAgentConfig, {"DOANET_SOURCE": "static"}, "sensor_ids"),
])
def test_bad_agent_config_names_the_key(cls: type, env: dict[str, str], key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        load_config(cls, env=env)


def test_unknown_robot_stops_start_up() -> None:
    cfg = load_config(PoseAgentConfig, env={"DOANET_SCENE": str(DEFAULT_SCENE), "DOANET_ROBOT_ID": "ghost"})
    with pytest.raises(ConfigError, match="ghost"):
        make_source(cfg)


def test_static_source() -> None:
    cfg = load_config(PoseAgentConfig, env={"DOANET_SOURCE": "static", "DOANET_SENSOR_IDS": "a,b",
                                            "DOANET_POSITION_M": "1,2,0.5", "DOANET_YAW_DEG": "90"})
    poses = make_source(cfg).poses(0)
    assert [p.sensor_id for p in poses] == ["a", "b"]
    assert poses[0].pose.position_m == (1.0, 2.0, 0.5)
    assert poses[0].pose.yaw_rad == pytest.approx(math.pi / 2)
    assert isinstance(poses[0].pose, Pose)


def test_hop_setting() -> None:
    base = {"DOANET_SCENE": str(DEFAULT_SCENE), "DOANET_SENSOR_ID": "kinect-sw"}
    assert load_config(DoaAgentConfig, env=base).processing().hop == 128  # a quarter of the 512-sample frame
    assert load_config(DoaAgentConfig, env={**base, "DOANET_HOP": "256"}).processing().hop == 256
    with pytest.raises(ConfigError, match="hop"):
        load_config(DoaAgentConfig, env={**base, "DOANET_HOP": "600"})
