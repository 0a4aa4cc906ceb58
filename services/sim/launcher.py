"""Starting and stopping a graph of doanet processes (the demo, the end-to-end tests).

Every service is its own ``python -m services.cli ...`` subprocess in its own
session, configured through ``DOANET_*`` environment variables — the same way
docker-compose configures its containers. Nothing forks after a zenoh session
exists.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from doanet.common.scene import Scene


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for_port(port: int, timeout_s: float = 15.0, host: str = "127.0.0.1") -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.5)  # a host in another network namespace may not answer at once
            if s.connect_ex((host, port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on {host}:{port} after {timeout_s} s")


def reap(procs: Iterable[subprocess.Popen[bytes]], timeout_s: float) -> None:
    """Wait for processes already asked to stop; kill the process group of any still running at the deadline."""
    deadline = time.monotonic() + timeout_s
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


@dataclass(frozen=True)
class ProcessSpec:
    """One service process: its sub-command and the environment that configures it."""

    name: str
    command: tuple[str, ...]
    env: Mapping[str, str] = field(default_factory=dict)


def scene_graph(scene: Scene, scene_file: str, site: str, endpoint: str, epoch_ns: int,
                extra: Mapping[str, Mapping[str, str]] | None = None, doa_source: str = "sim") -> list[ProcessSpec]:
    """Pose and DOA agents for every robot and sensor of a scene, and the fusion.

    ``doa_source`` is ``sim`` (each agent synthesises its microphones and runs the audio pipeline) or
    ``bearings`` (the geometric simulator).
    """
    extra = extra or {}
    common = {"DOANET_SITE": site, "DOANET_CONNECT": endpoint, "DOANET_SCENE": scene_file,
              "DOANET_SCENE_EPOCH_NS": str(epoch_ns)}
    specs = []
    for robot in scene.robots:
        specs.append(ProcessSpec(f"pose-{robot.robot_id}", ("pose-agent",),
                                 {**common, "DOANET_ROBOT_ID": robot.robot_id, "DOANET_SOURCE": "scene",
                                  "DOANET_SERVICE_ID": robot.robot_id, **extra.get("pose-agent", {})}))
        for sensor in robot.sensors:
            specs.append(ProcessSpec(f"doa-{sensor.sensor_id}", ("doa-agent",),
                                     {**common, "DOANET_SENSOR_ID": sensor.sensor_id, "DOANET_SOURCE": doa_source,
                                      "DOANET_SERVICE_ID": sensor.sensor_id, **extra.get("doa-agent", {})}))
    specs.append(ProcessSpec("fusion", ("fusion",), {"DOANET_SITE": site, "DOANET_CONNECT": endpoint,
                                                      **extra.get("fusion", {})}))
    return specs


class ProcessGroup:
    """Runs specs as subprocesses; ``restart_dead`` starts again what died; ``stop`` ends them all."""

    def __init__(self, log_dir: Path | None = None) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.restarts: dict[str, int] = {}
        self._started: dict[str, float] = {}
        self._specs: dict[str, ProcessSpec] = {}
        self._logs: list[IO[bytes]] = []

    def start(self, spec: ProcessSpec, stdout: int | IO[bytes] | None = None) -> subprocess.Popen[bytes]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("DOANET_")}
        env.update(spec.env)
        env["PYTHONUNBUFFERED"] = "1"
        # Many small services share few cores: one BLAS thread each, or they fight over every core.
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env.setdefault(var, "1")
        out: int | IO[bytes] | None = stdout
        if out is None and self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            mode = "ab" if spec.name in self._specs else "wb"  # a restarted service appends to its log
            log = open(self.log_dir / f"{spec.name}.log", mode)  # noqa: SIM115 - closed in stop()
            self._logs.append(log)
            out = log
        proc = subprocess.Popen([sys.executable, "-m", "doanet", *spec.command], env=env, stdout=out,
                                stderr=subprocess.STDOUT if out is not None else None, start_new_session=True)
        self.procs[spec.name] = proc
        self._started[spec.name] = time.monotonic()
        if stdout is None:  # a process writing to a caller's stream is the caller's to restart
            self._specs[spec.name] = spec
        return proc

    def restart_dead(self, max_restarts: int = 10, min_uptime_s: float = 3.0) -> list[str]:
        """Start again every service that exited after running ``min_uptime_s`` at least (one that fails
        at start-up, e.g. on bad config, would fail again), at most ``max_restarts`` times each; their names.

        The demo's supervisor calls this as docker-compose's ``restart: unless-stopped`` would: a service
        that dies of a bug or of its input comes back, and the others reconnect to it by themselves.
        """
        restarted = []
        for name in self.dead():
            spec = self._specs.get(name)
            ran_s = time.monotonic() - self._started[name]  # up to when it was noticed dead: a bound
            if spec is None or self.restarts.get(name, 0) >= max_restarts or ran_s < min_uptime_s:
                continue
            self.restarts[name] = self.restarts.get(name, 0) + 1
            self.start(spec)
            restarted.append(name)
        return restarted

    def start_router(self, port: int = 0, *args: str, env: Mapping[str, str] | None = None,
                     timeout_s: float = 15.0) -> str:
        """Start ``doanet router`` on 127.0.0.1 (a free port when 0), wait until it listens; its endpoint."""
        port = port or free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        self.start(ProcessSpec("router", ("router", *args, "--listen", endpoint), env or {}))
        wait_for_port(port, timeout_s)
        return endpoint

    def dead(self) -> list[str]:
        return [name for name, p in self.procs.items() if p.poll() is not None]

    def stop(self, timeout_s: float = 5.0) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        reap(self.procs.values(), timeout_s)
        for log in self._logs:
            log.close()
        self._logs.clear()
