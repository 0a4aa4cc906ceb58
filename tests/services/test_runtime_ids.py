"""Service ids are unique by default and every service says, in one line, what it is and where it connects."""

from __future__ import annotations

import os

from doanet.common.config import load_config
from doanet.services.clients.config import WatchConfig
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.fusion.config import FusionConfig
from doanet.services.pose_agent.config import PoseAgentConfig
from doanet.services.runtime import default_service_id, startup_line

SCENE = {"DOANET_SCENE": "deploy/scenes/default.toml"}


def test_agents_are_named_after_their_sensor_or_robot() -> None:
    a = load_config(DoaAgentConfig, env={**SCENE, "DOANET_SENSOR_ID": "kinect-sw"})
    b = load_config(DoaAgentConfig, env={**SCENE, "DOANET_SENSOR_ID": "kinect-se"})
    assert default_service_id(a, "doa-agent") == "kinect-sw" != default_service_id(b, "doa-agent")
    pose = load_config(PoseAgentConfig, env={**SCENE, "DOANET_ROBOT_ID": "rover"})
    assert default_service_id(pose, "pose-agent") == "rover"
    chosen = load_config(DoaAgentConfig, env={**SCENE, "DOANET_SERVICE_ID": "mine"})
    assert default_service_id(chosen, "doa-agent") == "mine"


def test_services_without_a_subject_get_host_and_pid() -> None:
    sid = default_service_id(load_config(WatchConfig, env={}), "watch")
    assert sid.startswith("watch-") and sid.endswith(f"-{os.getpid()}")


def test_startup_line_names_role_id_site_endpoints_and_method() -> None:
    cfg = load_config(FusionConfig, env={"DOANET_SITE": "lab2", "DOANET_CONNECT": "tcp/10.0.0.1:7447",
                                         "DOANET_DIMS": "3"})
    line = startup_line(cfg, "fusion", "fusion-x")
    assert line.startswith("fusion fusion-x started: site lab2, client (connect tcp/10.0.0.1:7447)")
    assert "method=ml" in line and "dims=3" in line
    agent = load_config(DoaAgentConfig, env={**SCENE, "DOANET_SENSOR_ID": "k", "DOANET_SOURCE": "sim"})
    assert "source=sim" in startup_line(agent, "doa-agent", "k")
