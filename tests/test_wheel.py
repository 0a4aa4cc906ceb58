"""The wheel as a newcomer installs it: built, installed into a fresh venv, used from an empty folder.

One test (it takes a while): build the wheel without network (``--no-build-isolation``), make a fresh venv
without the checkout, install the wheel with ``--no-deps`` and reach the dependencies through a path entry
to this interpreter's site-packages (the editable install's own ``.pth`` hooks there are not processed, so
only the wheel's ``doanet`` is importable). Then, from an empty folder: ``doanet --version``, the router on
its packaged config, and a short demo that must report a mean error.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import sysconfig
import time
import venv
from pathlib import Path

import pytest

from doanet.services.sim.launcher import free_port, wait_for_port
from tests.paths import REPO_ROOT


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s)


def _fresh_venv(root: Path, wheel: Path) -> Path:
    """A venv holding only the wheel's files; returns its bin folder."""
    venv.EnvBuilder(with_pip=False).create(root)
    python = root / "bin" / "python"
    purelib = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], root,
                        dict(os.environ), 60).stdout.strip())
    out = _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index", "-q",
                str(wheel)], root, dict(os.environ), 300)
    assert out.returncode == 0, out.stderr
    installed = sorted(p.name for p in purelib.iterdir() if not p.name.startswith("_"))
    assert installed == ["doanet", "doanet-0.1.0.dist-info"], installed  # nothing else lands in site-packages
    (purelib / "zz_doanet_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return root / "bin"


@pytest.mark.e2e
@pytest.mark.timeout(600)
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path: Path) -> None:
    out = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                str(tmp_path / "dist"), str(REPO_ROOT)], tmp_path, dict(os.environ), 300)
    assert out.returncode == 0, out.stderr
    [wheel] = (tmp_path / "dist").glob("doanet-*.whl")
    bin_dir = _fresh_venv(tmp_path / "venv", wheel)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DOANET_", "PYTHON", "VIRTUAL_ENV"))}
    env["PATH"] = f"{bin_dir}{os.pathsep}{env.get('PATH', '')}"
    doanet = str(bin_dir / "doanet")

    where = _run([str(bin_dir / "python"), "-c", "import doanet; print(doanet.__file__)"], empty, env, 60)
    assert where.stdout.startswith(str(tmp_path / "venv")), where
    version = _run([doanet, "--version"], empty, env, 60)
    assert version.returncode == 0 and version.stdout.strip() == "doanet 0.1.0", version

    port = free_port()
    router = subprocess.Popen([doanet, "router", "--listen", f"tcp/127.0.0.1:{port}"], cwd=empty, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_for_port(port, timeout_s=60)
        # The compose health check; the router listens a moment before it declares its liveliness token.
        deadline = time.monotonic() + 60
        while True:
            status = _run([doanet, "status", "--connect", f"tcp/127.0.0.1:{port}", "--expect", "router"], empty,
                          env, 90)
            if status.returncode == 0 or time.monotonic() > deadline:
                break
        assert status.returncode == 0 and '"doanet/lab/alive/router/' in status.stdout, status
        missing = _run([doanet, "status", "--connect", f"tcp/127.0.0.1:{port}", "--expect", "fusion"], empty, env, 90)
        assert missing.returncode == 1, missing  # no fusion there: unhealthy
    finally:
        router.terminate()
        router_log = router.communicate(timeout=30)[0]
    assert "router.json5" in router_log  # the packaged config, named in its start-up line

    demo = _run([doanet, "demo", "--duration-s", "8", "--doa-source", "bearings", "--scene",
                 "deploy/scenes/default.toml"], empty, env, 240)
    assert demo.returncode == 0, demo.stdout + demo.stderr
    match = re.search(r"mean_error_m=([0-9.]+)", demo.stdout)
    assert match is not None and float(match.group(1)) < 1.0, demo.stdout
