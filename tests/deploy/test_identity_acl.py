"""The identity-binding profile: ``doanet acl`` rules on a real router, each "cannot" shown on loopback.

A spy identity that may read everything routed (added here, not part of the profile) sees what got
through: a forged message is one it never receives, although a legitimate message sent after the
forgery on the same link arrives.
"""

from __future__ import annotations

import json
import queue
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import json5
import pytest
import zenoh

from doanet.common.scene import load_scene
from doanet.common.zenoh_session import DEPLOY_ZENOH
from doanet.services.router.acl import router_config
from doanet.services.sim.config import DEFAULT_SCENE
from doanet.services.sim.launcher import free_port
from tests.paths import REPO_ROOT

ROBOTS = {"robot1": ("k1",), "robot2": ("k2",)}
IDS = ["robot1", "robot2", "fusion", "client", "spy"]


def _with_spy(conf: dict[str, Any], attribute: str) -> dict[str, Any]:
    acl = conf["access_control"]
    everything = ["doanet/**"]
    acl["rules"] += [{"id": "spy in", "permission": "allow", "flows": ["ingress"], "key_exprs": everything,
                      "messages": ["declare_subscriber", "query", "liveliness_query", "declare_liveliness_subscriber"]},
                     {"id": "spy out", "permission": "allow", "flows": ["egress"], "key_exprs": everything,
                      "messages": ["put", "reply", "liveliness_token"]}]
    acl["subjects"].append({"id": "spy", attribute: ["spy"]})
    acl["policies"].append({"rules": ["spy in", "spy out"], "subjects": ["spy"]})
    return conf


def _client(endpoint: str, **transport: Any) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("connect/timeout_ms", "3000")
    for key, value in transport.items():
        conf.insert_json5(f"transport/{key}", json.dumps(value))
    return conf


class Spy:
    """Everything of ``doanet/**`` that reaches the spy: samples and liveliness tokens."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.samples: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.tokens: queue.Queue[str] = queue.Queue()
        self._subs = [
            *(session.declare_subscriber(k, lambda s: self.samples.put((str(s.key_expr), s.payload.to_bytes())))
              for k in ("doanet/lab/**", "doanet/other/**")),
            session.liveliness().declare_subscriber("doanet/**", lambda s: self.tokens.put(str(s.key_expr)))]

    def after(self, put: Callable[[], None], key: str, timeout_s: float = 8.0) -> list[tuple[str, bytes]]:
        """Everything received until ``put`` (repeated until routed) is seen on ``key``."""
        got: list[tuple[str, bytes]] = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            put()
            try:
                while True:
                    item = self.samples.get(timeout=0.1)
                    got.append(item)
                    if item[0] == key:
                        return got
            except queue.Empty:
                pass
        raise AssertionError(f"nothing on {key} within {timeout_s} s; got {got}")

    def tokens_until(self, key: str, timeout_s: float = 8.0) -> list[str]:
        got: list[str] = []
        deadline = time.monotonic() + timeout_s
        while key not in got:
            assert time.monotonic() < deadline, f"no token {key}; got {got}"
            try:
                got.append(self.tokens.get(timeout=0.1))
            except queue.Empty:
                pass
        return got

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


@pytest.fixture
def usrpwd(tmp_path: Path) -> Iterator[str]:
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{i}:{i}-secret\n" for i in IDS))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf = _with_spy(router_config("lab", ROBOTS, ("fusion",), ("client",), "usrpwd", (endpoint,), str(users)),
                     "usernames")
    with zenoh.open(zenoh.Config.from_json5(json.dumps(conf))):
        yield endpoint


def _user(endpoint: str, who: str, password: str | None = None) -> zenoh.Session:
    return zenoh.open(_client(endpoint, auth={"usrpwd": {"user": who, "password": password or f"{who}-secret"}}))


def test_a_robot_publishes_its_own_sensors_only(usrpwd: str) -> None:
    with _user(usrpwd, "spy") as spy_s, _user(usrpwd, "robot1") as robot1:
        spy = Spy(spy_s)
        own = robot1.declare_publisher("doanet/lab/doa/k1")
        spy.after(lambda: own.put(b"probe"), "doanet/lab/doa/k1")
        for forged in ("doanet/lab/doa/k2", "doanet/lab/pose/k2", "doanet/other/doa/k1", "doanet/lab/sources",
                       "doanet/lab/slam/robot2"):
            robot1.declare_publisher(forged).put(b"forged")
            robot1.put(forged, b"forged")
        robot1.declare_publisher("doanet/lab/pose/k1").put(b"own pose")
        got = spy.after(lambda: own.put(b"after"), "doanet/lab/doa/k1")
        assert {k for k, _ in got} <= {"doanet/lab/doa/k1", "doanet/lab/pose/k1"}, got
        robot1.liveliness().declare_token("doanet/lab/alive/doa-agent/k2")  # robot2's agent: denied
        robot1.liveliness().declare_token("doanet/lab/alive/fusion/fusion")  # the fusion's: denied
        robot1.liveliness().declare_token("doanet/lab/alive/doa-agent/k1")  # its own: allowed
        tokens = spy.tokens_until("doanet/lab/alive/doa-agent/k1")
        assert set(tokens) == {"doanet/lab/alive/doa-agent/k1"}, tokens
        spy.close()


def _replies(session: zenoh.Session, key: str) -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in session.get(key, timeout=2.0) if r.ok is not None]


def test_status_and_estimates_come_only_from_who_owns_them(usrpwd: str) -> None:
    with _user(usrpwd, "spy") as spy_s, _user(usrpwd, "robot1") as robot1, _user(usrpwd, "fusion") as fusion, \
            _user(usrpwd, "client") as client:
        spy = Spy(spy_s)
        fusion_key, robot_key = "doanet/lab/status/fusion/fusion", "doanet/lab/status/doa-agent/k1"
        for who, session in (("robot1", robot1), ("client", client)):  # impostors at the fusion's status key
            session.declare_queryable(fusion_key, lambda q, w=who: q.reply(fusion_key, w))
        fusion.declare_queryable(fusion_key, lambda q: q.reply(fusion_key, b"fusion"))
        robot1.declare_queryable(robot_key, lambda q: q.reply(robot_key, b"robot1"))
        deadline = time.monotonic() + 8.0
        while sorted(_replies(spy_s, "doanet/lab/status/**")) != [b"fusion", b"robot1"] and time.monotonic() < deadline:
            pass
        assert sorted(_replies(spy_s, "doanet/lab/status/**")) == [b"fusion", b"robot1"]
        client.put("doanet/lab/sources", b"forged by a client")
        client.put("doanet/lab/doa/k1", b"forged by a client")
        client.liveliness().declare_token("doanet/lab/alive/fusion/fusion")
        fusion.declare_publisher("doanet/lab/doa/k1").put(b"forged by the fusion")
        estimates = fusion.declare_publisher("doanet/lab/sources")
        got = spy.after(lambda: estimates.put(b"from the fusion"), "doanet/lab/sources")
        assert got == [("doanet/lab/sources", b"from the fusion")], got
        robot1.liveliness().declare_token("doanet/lab/alive/fusion-replica/1.fusion")  # denied: not a fusion
        fusion.liveliness().declare_token("doanet/lab/alive/fusion-replica/1.other")  # denied: not its id
        fusion.liveliness().declare_token("doanet/lab/alive/fusion-replica/2.fusion")
        fusion.liveliness().declare_token("doanet/lab/alive/fusion/fusion")
        tokens = spy.tokens_until("doanet/lab/alive/fusion/fusion")
        assert set(tokens) == {"doanet/lab/alive/fusion-replica/2.fusion", "doanet/lab/alive/fusion/fusion"}, tokens
        spy.close()


def test_a_wrong_or_borrowed_password_is_refused(usrpwd: str) -> None:
    with pytest.raises(zenoh.ZError):
        _user(usrpwd, "robot1", "robot2-secret")


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("tls")
    subprocess.run([str(REPO_ROOT / "scripts" / "make-certs"), str(d), *IDS], check=True, capture_output=True)
    return d


def _tls(endpoint: str, certs: Path, who: str) -> zenoh.Session:
    return zenoh.open(_client(endpoint, link={"tls": {
        "root_ca_certificate": str(certs / "ca.pem"), "enable_mtls": True,
        "connect_private_key": str(certs / f"{who}.key"), "connect_certificate": str(certs / f"{who}.pem")}}))


def test_a_robot_certificate_speaks_for_its_robot_only(certs: Path) -> None:
    endpoint = f"tls/localhost:{free_port()}"
    conf = _with_spy(router_config("lab", ROBOTS, ("fusion",), ("client",), "tls", (endpoint,),
                                   tls_dir=str(certs)), "cert_common_names")
    with zenoh.open(zenoh.Config.from_json5(json.dumps(conf))), _tls(endpoint, certs, "spy") as spy_s, \
            _tls(endpoint, certs, "robot2") as robot2:
        spy = Spy(spy_s)
        robot2.declare_publisher("doanet/lab/doa/k1").put(b"robot2 as robot1")
        own = robot2.declare_publisher("doanet/lab/doa/k2")
        assert spy.after(lambda: own.put(b"own"), "doanet/lab/doa/k2") == [("doanet/lab/doa/k2", b"own")]
        with pytest.raises(zenoh.ZError):  # the router's certificate is for serving, not for logging in
            _tls(endpoint, certs, "router")
        spy.close()


def test_the_shipped_acl_is_the_generators_for_the_default_scene() -> None:
    shipped = json5.loads((DEPLOY_ZENOH / "router-acl.json5").read_text())
    robots = {r.robot_id: tuple(s.sensor_id for s in r.sensors) for r in load_scene(DEFAULT_SCENE).robots}
    assert shipped == router_config("lab", robots, ("fusion",), ("client",), "usrpwd")
    assert shipped["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
