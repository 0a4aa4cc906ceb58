from pathlib import Path

import pytest
import zenoh

from doanet.common import zenoh_session
from doanet.common.config import ConfigError, ServiceConfig
from doanet.common.zenoh_session import DEPLOY_ZENOH, ZenohUnavailable, load_json5, open_session, session_config


def test_every_deploy_config_loads() -> None:
    files = sorted(DEPLOY_ZENOH.glob("*.json5"))
    assert len(files) >= 5
    for f in files:
        load_json5(f)


def test_bad_json5_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'client', connect: { endpoints: [ }")
    with pytest.raises(ConfigError, match=r"bad\.json5"):
        load_json5(bad)
    unknown = tmp_path / "unknown.json5"
    unknown.write_text("{ mdoe: 'client' }")
    with pytest.raises(ConfigError, match=r"unknown\.json5"):
        load_json5(unknown)


def test_settings_win_over_the_file_and_scouting_is_off() -> None:
    cfg = ServiceConfig(connect=("tcp/10.1.2.3:7447",), zenoh_config=str(DEPLOY_ZENOH / "client.json5"))
    conf = session_config(cfg)
    assert '"tcp/10.1.2.3:7447"' in conf.get_json("connect/endpoints")
    assert conf.get_json("scouting/multicast/enabled") == "false"


def test_an_unreachable_router_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(conf: zenoh.Config) -> zenoh.Session:
        raise zenoh.ZError("Unable to connect to any of [tcp/127.0.0.1:1]! at /src/orchestrator.rs:1.")

    monkeypatch.setattr(zenoh_session.zenoh, "open", refuse)
    with pytest.raises(ZenohUnavailable, match=r"tcp/127\.0\.0\.1:1.*Is a router running") as info:
        open_session(ServiceConfig(connect=("tcp/127.0.0.1:1",)))
    assert "orchestrator.rs" not in str(info.value)
