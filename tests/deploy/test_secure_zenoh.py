"""The secure zenoh configs of deploy/zenoh: mutual TLS, and user/password with access control.

The real files are loaded; the tests only point their certificate and password paths at files made
here and their endpoints at free loopback ports.
"""

from __future__ import annotations

import json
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
    users.write_text("kinect-sw:sw-secret\nkinect-se:se-secret\nfusion:fusion-secret\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(_conf("router-acl.json5", listen__endpoints=[endpoint],
                          transport__auth__usrpwd__dictionary_file=str(users))):
        yield endpoint


def _user(endpoint: str, user: str, password: str) -> zenoh.Config:
    return _conf("client.json5", connect__endpoints=[endpoint],
                 transport__auth__usrpwd={"user": user, "password": password})


def test_the_shipped_acl_binds_each_robot_to_its_sensors(acl_router: str) -> None:
    """The file itself, in zenoh; tests/deploy/test_identity_acl.py shows every rule of the profile."""
    with zenoh.open(_user(acl_router, "kinect-sw", "sw-secret")) as sw, \
            zenoh.open(_user(acl_router, "kinect-se", "se-secret")) as se, \
            zenoh.open(_user(acl_router, "fusion", "fusion-secret")) as fusion:
        doas = fusion.declare_subscriber("doanet/lab/doa/*")
        own = sw.declare_publisher("doanet/lab/doa/kinect-sw")
        _until_routed(lambda: own.put(b"probe"), doas)
        se.declare_publisher("doanet/lab/doa/kinect-sw").put(b"kinect-se speaking for kinect-sw")
        se_own = se.declare_publisher("doanet/lab/doa/kinect-se")
        got = []
        deadline = time.monotonic() + 8.0
        while b"from kinect-se" not in got:
            assert time.monotonic() < deadline, f"kinect-se's own DOA never arrived: {got}"
            se_own.put(b"from kinect-se")
            time.sleep(0.01)
            while (sample := doas.try_recv()) is not None:
                got.append(bytes(sample.payload.to_bytes()))
        assert b"kinect-se speaking for kinect-sw" not in got
        doas.undeclare()


def test_wrong_password_is_refused(acl_router: str) -> None:
    with pytest.raises(zenoh.ZError):
        zenoh.open(_user(acl_router, "kinect-sw", "se-secret"))
