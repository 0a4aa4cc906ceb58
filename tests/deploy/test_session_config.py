"""Where a session connects and a router listens: flags override the JSON5 file, never a silent default."""

from __future__ import annotations

import json
from pathlib import Path

import json5

from doanet.common.config import load_config
from doanet.common.zenoh_session import DEFAULT_CONNECT, DEPLOY_ZENOH, session_config
from doanet.services.cli import main as cli_main
from doanet.services.fusion.config import FusionConfig
from doanet.services.router.config import RouterConfig


def _connect(env: dict[str, str]) -> list[str]:
    return list(json.loads(session_config(load_config(FusionConfig, env=env)).get_json("connect/endpoints")))


def test_the_files_connect_is_kept_unless_a_setting_overrides_it() -> None:
    tls = str(DEPLOY_ZENOH / "client-tls.json5")
    assert _connect({"DOANET_ZENOH_CONFIG": tls}) == ["tls/router:7447"]
    assert _connect({"DOANET_ZENOH_CONFIG": tls, "DOANET_CONNECT": "tls/r2:7447"}) == ["tls/r2:7447"]
    assert _connect({}) == list(DEFAULT_CONNECT)


def test_a_router_without_listen_listens_on_loopback_only() -> None:
    for name in ("router.json5", "router-tls.json5", "router-acl.json5"):
        endpoints = json5.loads((DEPLOY_ZENOH / name).read_text())["listen"]["endpoints"]
        assert all("/127.0.0.1:" in e for e in endpoints), (name, endpoints)
    listen = session_config(load_config(RouterConfig, env={})).get_json("listen/endpoints")
    assert json.loads(listen) == ["tcp/127.0.0.1:7447"]


def test_doanet_acl_writes_a_router_config(tmp_path: Path) -> None:
    out = tmp_path / "acl.json5"
    assert cli_main(["acl", "--robots", "r1=k1+k2", "--fusions", "fa", "--fusions", "fb", "--auth", "tls",
                     "--out", str(out)]) == 0
    conf = json5.loads(out.read_text())
    assert conf["listen"]["endpoints"] == ["tls/127.0.0.1:7447"]
    assert [s["id"] for s in conf["access_control"]["subjects"]] == ["r1", "fa", "fb", "client"]
    assert conf["access_control"]["subjects"][0] == {"id": "r1", "cert_common_names": ["r1"]}
    assert cli_main(["acl", "--robots", "r1=k1", "--clients", "r1"]) == 2  # one identity, two roles
