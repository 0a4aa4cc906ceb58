"""The whole graph behind the access-controlled router of deploy/zenoh/router-acl.json5.

Each robot logs in as itself (its robot id), the fusion and the client as theirs; the estimates still
flow, so the ACL allows everything doanet needs (and the deploy tests show it denies what it must).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode
from doanet.common.messages import SourceEstimates
from doanet.common.scene import load_scene
from doanet.common.zenoh_session import DEPLOY_ZENOH
from doanet.services.sim.config import DEFAULT_SCENE
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec, scene_graph
from tests.conftest import Collector

pytestmark = pytest.mark.e2e
PASSWORDS = {"kinect-sw": "sw-s3cret", "kinect-se": "se-s3cret", "rover": "r0ver", "fusion": "fu510n",
             "client": "c1ient"}


def _client_config(tmp_path: Path, user: str) -> Path:
    path = tmp_path / f"{user}.json5"
    path.write_text(json.dumps({"mode": "client", "transport": {"auth": {"usrpwd": {
        "user": user, "password": PASSWORDS[user]}}}}))
    return path


def test_estimates_flow_through_the_acl_router(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    router_conf = tmp_path / "router.json5"
    router_conf.write_text((DEPLOY_ZENOH / "router-acl.json5").read_text().replace("/etc/doanet/users.txt",
                                                                                  str(users)))
    group = ProcessGroup(tmp_path / "logs")
    scene = load_scene(DEFAULT_SCENE)
    robot_of = {s.sensor_id: r.robot_id for r in scene.robots for s in r.sensors}
    try:
        endpoint = group.start_router(0, "--zenoh-config", str(router_conf))
        epoch = time.time_ns()
        specs = scene_graph(scene, str(DEFAULT_SCENE), "lab", endpoint, epoch, doa_source="bearings")
        for spec in specs:
            role = {"pose-agent": spec.env.get("DOANET_ROBOT_ID", ""), "fusion": "fusion",
                    "doa-agent": robot_of.get(spec.env.get("DOANET_SENSOR_ID", ""), "")}[spec.command[0]]
            group.start(ProcessSpec(spec.name, spec.command,
                                    {**spec.env, "DOANET_ZENOH_CONFIG": str(_client_config(tmp_path, role))}))
        conf = zenoh.Config.from_file(str(_client_config(tmp_path, "client")))
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        with zenoh.open(conf) as session:
            estimates = Collector(session, keys.sources("lab"), lambda b: decode(b, SourceEstimates))
            estimates.wait_for(lambda items: len(items) >= 3, 60.0)
            estimates.close()
        assert group.dead() == []
    finally:
        group.stop()
        for log in sorted((tmp_path / "logs").glob("*.log")):
            print(f"--- {log.name}\n{log.read_text()[-1500:]}")
