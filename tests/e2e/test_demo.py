"""`doanet demo` as a newcomer runs it: it ends with its summary, and Ctrl-C leaves nothing behind."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from doanet.services.sim.launcher import free_port

pytestmark = pytest.mark.e2e


def _demo(tmp_path: Path, port: int, duration_s: float) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DOANET_")}
    return subprocess.Popen(
        [sys.executable, "-m", "doanet", "demo", "--duration-s", str(duration_s), "--port", str(port),
         "--log-dir", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
        start_new_session=True)


def _processes_using(port: int) -> list[int]:
    """PIDs of processes whose environment or command line names the demo's router port."""
    needle = f"127.0.0.1:{port}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if needle in (entry / "environ").read_bytes() or needle in (entry / "cmdline").read_bytes():
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def test_demo_ends_with_its_summary(tmp_path: Path) -> None:
    port = free_port()
    proc = _demo(tmp_path, port, 6.0)
    out, _ = proc.communicate(timeout=240)  # the demo waits up to 120 s for its services on a busy machine
    assert proc.returncode == 0, out
    assert "summary: estimates=" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["estimates"] > 10 and summary["sensors"] == 3
    assert summary["mean_error_m"] < 0.6
    assert _processes_using(port) == []


def test_ctrl_c_stops_the_demo_and_every_process(tmp_path: Path) -> None:
    port = free_port()
    proc = _demo(tmp_path, port, 60.0)
    assert proc.stdout is not None
    deadline = time.monotonic() + 150  # the demo waits up to 120 s for its services on a busy machine
    for line in proc.stdout:  # wait until estimates are being shown
        if re.match(r"^\d\d:\d\d:\d\d\.\d{3} ", line):
            break
        assert time.monotonic() < deadline, "no estimate shown within 150 s"
    assert len(_processes_using(port)) >= 8  # router, 3 pose + 3 doa agents, fusion, watch
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does to the foreground group
    proc.communicate(timeout=30)
    assert proc.returncode == 130
    deadline = time.monotonic() + 5
    while _processes_using(port) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_using(port) == []
