"""What users type: endpoints, scene files and paths are checked up front, with one line naming the problem."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from doanet.common.config import ConfigError, ServiceConfig, load_config
from doanet.common.endpoints import endpoint_problem
from doanet.common.resources import data_path, user_path
from doanet.common.scene import check_arrays, load_scene
from tests.paths import REPO_ROOT


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "tls/router.lab:7447", "udp/[::1]:7447",
                                      "quic/10.0.0.2:7447?iface=eth0", "ws/h:80", "unixsock-stream//tmp/z.sock"])
def test_good_endpoints_pass(endpoint: str) -> None:
    assert endpoint_problem(endpoint) is None


@pytest.mark.parametrize(("endpoint", "expected"), [
    ("tcp/localhost", "has no port"), ("udpp/1.2.3.4:7447", "protocol must be one of"),
    ("localhost:7447", "protocol must be one of"), ("tcp/h:0", "from 1 to 65535"), ("tcp/h:x", "from 1 to 65535"),
    ("tcp/:7447", "has no port"), ("unixsock-stream/", "no address"),
])
def test_bad_endpoints_are_named(endpoint: str, expected: str) -> None:
    problem = endpoint_problem(endpoint)
    assert problem is not None and expected in problem and repr(endpoint) in problem


def test_config_refuses_a_bad_endpoint_naming_the_key() -> None:
    with pytest.raises(ConfigError, match="config key 'connect': 'tcp/localhost' has no port"):
        load_config(ServiceConfig, env={"DOANET_CONNECT": "tcp/localhost"})
    assert load_config(ServiceConfig, env={"DOANET_LISTEN": "tcp/127.0.0.1:0"}).listen == ("tcp/127.0.0.1:0",)


def _scene(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\nroom_m = [6.0, 5.0, 3.0]\n' + text)
    return path


def test_scene_typo_is_named_with_file_key_and_suggestion(tmp_path: Path) -> None:
    path = _scene(tmp_path, "rt60 = 0.3\n")
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    assert str(path) in str(info.value) and "unknown key 'rt60' in the top level; did you mean 'rt60_s'?" in str(
        info.value)


def test_scene_typo_in_a_nested_table(tmp_path: Path) -> None:
    path = _scene(tmp_path, '[[robots]]\nid = "r"\nposition_m = [1, 1, 1]\n'
                            'sensors = [{ id = "k", array = "kinect", sigma = 5.0 }]\n')
    expected = r"unknown key 'sigma' in robots\[0\]\.sensors\[0\]; did you mean 'sigma_deg'"
    with pytest.raises(ConfigError, match=expected):
        load_scene(path)


def test_scene_with_an_unknown_array(tmp_path: Path) -> None:
    path = _scene(tmp_path, '[[robots]]\nid = "r"\nposition_m = [1, 1, 1]\n'
                            'sensors = [{ id = "k", array = "kinnect" }]\n')
    scene = load_scene(path)  # the array is checked by those who use it (demo, doa-agent), not by every reader
    with pytest.raises(ConfigError, match=r"sensor 'k' of robot 'r': unknown array 'kinnect'; known arrays: .*kinect"):
        check_arrays(scene)


def test_scene_missing_key_is_named(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\n')
    with pytest.raises(ConfigError, match="missing key 'room_m'"):
        load_scene(path)


def test_packaged_scenes_load() -> None:
    for path in sorted((REPO_ROOT / "deploy" / "scenes").glob("*.toml")):
        assert load_scene(path).robots


def test_readme_paths_fall_back_to_packaged_data_outside_the_checkout(tmp_path: Path) -> None:
    old = Path.cwd()
    os.chdir(tmp_path)
    try:
        assert user_path("deploy/scenes/default.toml") == data_path("scenes/default.toml")
        assert user_path("zenoh/router.json5") == data_path("zenoh/router.json5")
        assert load_scene("deploy/scenes/three_d.toml").name == "three_d"
        Path("deploy/scenes").mkdir(parents=True)
        Path("deploy/scenes/default.toml").write_text('name = "mine"\nroom_m = [3, 3, 3]\n')
        assert load_scene("deploy/scenes/default.toml").name == "mine"  # an existing path wins
        assert user_path("nowhere.toml") == Path("nowhere.toml")
    finally:
        os.chdir(old)


def test_watch_names_a_bad_scene_before_it_connects(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from doanet.services.cli import main

    path = tmp_path / "s.toml"
    path.write_text('name = "s"\n')
    # Nothing listens on port 1: a watch that connected first would fail on the connection (exit 3), not here.
    assert main(["watch", "--scene", str(path), "--connect", "tcp/127.0.0.1:1", "--duration-s", "1"]) == 2
    assert "missing key 'room_m'" in capsys.readouterr().err
