"""docker-compose.yml without a Docker engine: it parses, and maps onto the processes the tests start."""

from __future__ import annotations

import argparse
import re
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
SCENE = "deploy/scenes/default.toml"  # in the image: the packaged scene (common.resources.user_path)


def _env(service: dict[str, Any]) -> dict[str, str]:
    env: dict[str, str] = {}
    for line in (REPO_ROOT / service["env_file"]).read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            key, value = line.split("=", 1)
            env[key] = value
    env.update({k: str(v) for k, v in service.get("environment", {}).items()})
    return env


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
    env = _env(service)
    fields = {f"DOANET_{f.upper()}" for f in command.config().__dataclass_fields__}
    unknown = {k for k in env if k.startswith("DOANET_")} - fields
    assert not unknown, f"{name}: {unknown} are not settings of `doanet {sub}`"
    cfg = load_config(command.config(), argparse.Namespace(), env=env)  # validates like start-up does
    assert cfg.connect == ("tcp/router:7447",) and cfg.site == "lab"


def test_compose_runs_the_same_graph_as_the_tests() -> None:
    scene = load_scene(DEFAULT_SCENE)
    specs = scene_graph(scene, SCENE, "lab", "tcp/router:7447", 0)
    for spec in specs:
        service = SERVICES[spec.name]
        assert tuple(service["command"]) == spec.command
        env = _env(service)
        expected = {k: v for k, v in spec.env.items() if k != "DOANET_SCENE_EPOCH_NS"}
        assert {k: env.get(k) for k in expected} == expected, spec.name
    assert set(SERVICES) - {"router", "watch"} == {s.name for s in specs}


def test_dockerfile_copies_what_exists() -> None:
    text = (REPO_ROOT / "deploy" / "Dockerfile").read_text()
    for src in re.findall(r"^COPY (?!--from)(.+) \S+$", text, flags=re.M):
        for path in src.split():
            assert (REPO_ROOT / path).exists(), path
    assert SERVICES["fusion"]["build"]["dockerfile"] == "deploy/Dockerfile"


def test_image_installs_the_wheel_and_runs_unprivileged() -> None:
    text = (REPO_ROOT / "deploy" / "Dockerfile").read_text()
    build, final = text.split("\nFROM ", 2)[1:]  # two stages: build the wheel, then install only it
    assert "pip wheel" in build and " AS build" in build
    assert re.findall(r"^COPY (.+)$", final, flags=re.M) == ["--from=build /dist /dist"]  # no sources
    assert "pip install" in final and ".whl" in final and "rm -rf /dist" in final
    users = re.findall(r"^USER (\S+)$", final, flags=re.M)
    assert users and users[-1] not in ("root", "0")


def test_dockerignore_keeps_the_venv_and_git_out_of_the_context() -> None:
    ignored = (REPO_ROOT / ".dockerignore").read_text().split()
    assert {".venv", ".git", "build", "tests", "benchmarks"} <= set(ignored)


def test_services_wait_for_a_healthy_router_and_check_their_own_token() -> None:
    assert SERVICES["router"]["healthcheck"]["test"][0] in ("CMD", "CMD-SHELL")
    for name, service in SERVICES.items():
        if name == "router":
            continue
        assert service["depends_on"] == {"router": {"condition": "service_healthy"}}, name
        if "profiles" in service:  # clients run on demand: no health to wait for
            continue
        test = service["healthcheck"]["test"]
        assert test[:3] == ["CMD", "doanet", "status"] and "--expect" in test, name
        role, service_id = test[test.index("--expect") + 1].split("/")
        assert role == service["command"][0] and service_id == service["environment"]["DOANET_SERVICE_ID"], name
        argv = [a for a in test[3:]]
        cfg = load_config(BY_NAME["status"].config(), argparse.Namespace(
            expect=argv[argv.index("--expect") + 1], timeout_s=argv[argv.index("--timeout-s") + 1]), env=_env(service))
        assert cfg.expect == f"{role}/{service_id}"

