"""docker-compose.yml without a Docker engine: it parses, and maps onto the processes the tests start."""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from doanet.common.config import load_config
from doanet.common.scene import load_scene
from doanet.common.zenoh_session import load_json5
from doanet.services.cli import COMMANDS
from doanet.services.sim.config import DEFAULT_SCENE
from doanet.services.sim.launcher import scene_graph
from tests.paths import REPO_ROOT

COMPOSE = yaml.safe_load((REPO_ROOT / "docker-compose.yml").read_text())
SERVICES: dict[str, Any] = COMPOSE["services"]
BY_NAME = {c.name: c for c in COMMANDS}
IN_IMAGE = Path("/app")


def _env(service: dict[str, Any]) -> dict[str, str]:
    env: dict[str, str] = {}
    for line in (REPO_ROOT / service["env_file"]).read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            key, value = line.split("=", 1)
            env[key] = value
    env.update({k: str(v) for k, v in service.get("environment", {}).items()})
    return env


def _local(env: dict[str, str]) -> dict[str, str]:
    """The container's paths mapped onto this checkout (the Dockerfile copies the repo to /app)."""
    return {k: v.replace(str(IN_IMAGE), str(REPO_ROOT)) for k, v in env.items()}


def test_router_is_the_official_image_with_our_config() -> None:
    router = SERVICES["router"]
    image, tag = router["image"].split(":")
    assert image == "eclipse/zenoh"
    from importlib.metadata import version
    assert tag == version("eclipse-zenoh")
    host, container = router["volumes"][0].split(":")[:2]
    assert container in router["command"]
    load_json5(REPO_ROOT / host)  # exists and is valid zenoh config


@pytest.mark.parametrize("name", [n for n in SERVICES if n != "router"])
def test_every_service_is_a_real_subcommand_configured_by_environment(name: str) -> None:
    service = SERVICES[name]
    [sub] = service["command"]
    command = BY_NAME[sub]
    env = _local(_env(service))
    fields = {f"DOANET_{f.upper()}" for f in command.config().__dataclass_fields__}
    unknown = {k for k in env if k.startswith("DOANET_")} - fields
    assert not unknown, f"{name}: {unknown} are not settings of `doanet {sub}`"
    cfg = load_config(command.config(), argparse.Namespace(), env=env)  # validates like start-up does
    assert cfg.connect == ("tcp/router:7447",) and cfg.site == "lab"


def test_compose_runs_the_same_graph_as_the_tests() -> None:
    scene = load_scene(DEFAULT_SCENE)
    specs = scene_graph(scene, str(IN_IMAGE / "deploy/scenes/default.toml"), "lab", "tcp/router:7447", 0)
    for spec in specs:
        service = SERVICES[spec.name]
        assert tuple(service["command"]) == spec.command
        env = _env(service)
        expected = {k: v for k, v in spec.env.items() if k != "DOANET_SCENE_EPOCH_NS"}
        assert {k: env.get(k) for k in expected} == expected, spec.name
    assert set(SERVICES) - {"router", "watch"} == {s.name for s in specs}


def test_dockerfile_copies_what_exists() -> None:
    text = (REPO_ROOT / "deploy" / "Dockerfile").read_text()
    for src in re.findall(r"^COPY (.+) \S+$", text, flags=re.M):
        for path in src.split():
            assert (REPO_ROOT / path).exists(), path
    assert SERVICES["fusion"]["build"]["dockerfile"] == "deploy/Dockerfile"
