"""The secure zenoh configs of deploy/zenoh: mutual TLS, and user/password with access control.

The real files are loaded; the tests only point their certificate and password paths at files made
here and their endpoints at free loopback ports.
"""

from __future__ import annotations

import json
import queue
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from doanet.common.zenoh_session import DEPLOY_ZENOH, load_json5
from doanet.services.sim.launcher import free_port
from tests.paths import REPO_ROOT


def _conf(name: str, **overrides: object) -> zenoh.Config:
    conf = load_json5(DEPLOY_ZENOH / name)
    for key, value in overrides.items():
        conf.insert_json5(key.replace("__", "/"), json.dumps(value))
    return conf


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("tls")
    subprocess.run([str(REPO_ROOT / "scripts" / "make-certs"), str(d)], check=True, capture_output=True)
    return d


def _tls_client(certs: Path, endpoint: str, with_cert: bool = True) -> zenoh.Config:
    tls = {"root_ca_certificate": str(certs / "ca.pem"), "enable_mtls": True}
    if with_cert:
        tls |= {"connect_private_key": str(certs / "client.key"), "connect_certificate": str(certs / "client.pem")}
    return _conf("client-tls.json5", connect__endpoints=[endpoint], transport__link__tls=tls)


def _until_routed(put: Callable[[], None], sub: Any, timeout_s: float = 5.0) -> bytes:
    """Put until the subscriber receives (routes take a moment to settle); no fixed sleep."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        put()
        for _ in range(20):
            sample = sub.try_recv()
            if sample is not None:
                return bytes(sample.payload.to_bytes())
            time.sleep(0.005)
    raise AssertionError("nothing routed")


def test_mutual_tls(certs: Path) -> None:
    endpoint = f"tls/localhost:{free_port()}"
    router = _conf("router-tls.json5", listen__endpoints=[endpoint], transport__link__tls={
        "root_ca_certificate": str(certs / "ca.pem"), "listen_private_key": str(certs / "router.key"),
        "listen_certificate": str(certs / "router.pem"), "enable_mtls": True})
    with zenoh.open(router), zenoh.open(_tls_client(certs, endpoint)) as a, \
            zenoh.open(_tls_client(certs, endpoint)) as b:
        sub = b.declare_subscriber("doanet/lab/doa/k1")
        assert _until_routed(lambda: a.put("doanet/lab/doa/k1", b"over tls"), sub) == b"over tls"
        with pytest.raises(zenoh.ZError):  # no client certificate: the router refuses the link
            zenoh.open(_tls_client(certs, endpoint, with_cert=False))


@pytest.fixture
def acl_router(tmp_path: Path) -> Iterator[str]:
    users = tmp_path / "users.txt"
    users.write_text("robot:robot-secret\nfusion:fusion-secret\nclient:client-secret\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(_conf("router-acl.json5", listen__endpoints=[endpoint],
                          transport__auth__usrpwd__dictionary_file=str(users))):
        yield endpoint


def _user(endpoint: str, user: str, password: str) -> zenoh.Config:
    return _conf("client.json5", connect__endpoints=[endpoint],
                 transport__auth__usrpwd={"user": user, "password": password})


def test_roles_are_enforced(acl_router: str) -> None:
    with zenoh.open(_user(acl_router, "robot", "robot-secret")) as robot, \
            zenoh.open(_user(acl_router, "fusion", "fusion-secret")) as fusion, \
            zenoh.open(_user(acl_router, "client", "client-secret")) as client:
        seen: queue.Queue[tuple[str, bytes]] = queue.Queue()
        doas = fusion.declare_subscriber("doanet/lab/doa/*")
        estimates = client.declare_subscriber("doanet/lab/sources",
                                              lambda s: seen.put((str(s.key_expr), s.payload.to_bytes())))
        doa_pub = robot.declare_publisher("doanet/lab/doa/k1")  # declared, as the services do
        _until_routed(lambda: doa_pub.put(b"probe"), doas)
        robot.put("doanet/lab/sources", b"forged by a robot")  # denied: robots may not publish estimates
        doa_pub.put(b"after the forgery")
        while doas.recv().payload.to_bytes() != b"after the forgery":  # the forgery went through the router first
            pass
        fusion.declare_publisher("doanet/lab/sources").put(b"from the fusion")
        assert seen.get(timeout=5) == ("doanet/lab/sources", b"from the fusion")
        assert seen.empty()
        estimates.undeclare()


def test_wrong_password_is_refused(acl_router: str) -> None:
    with pytest.raises(zenoh.ZError):
        zenoh.open(_user(acl_router, "robot", "guess"))
