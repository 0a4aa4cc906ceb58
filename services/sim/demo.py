"""``doanet demo``: the whole multi-robot system on this machine, no Docker needed.

Starts a router, every robot's pose-agent and doa-agent, the fusion and
``watch`` as separate processes, shows ~20 s of estimates beside the truth,
prints the summary and stops everything (Ctrl-C too).
"""

from __future__ import annotations

import json
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from doanet.common.config import ServiceConfig, require, setting
from doanet.common.resources import data_path
from doanet.common.scene import load_scene
from doanet.services.command import Command
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec, free_port, scene_graph

DEFAULT_SCENE = data_path("scenes/default.toml")
#: The services take a few seconds to start on two cores: the scene (and the watch) start after them, so the
#: speaker's first spot is not missed.
STARTUP_S = 6.0


@dataclass(frozen=True)
class DemoConfig(ServiceConfig):
    scene: str = setting(str(DEFAULT_SCENE), "scene to simulate")
    duration_s: float = setting(20.0, "how long to watch the estimates")
    port: int = setting(0, "router port on 127.0.0.1 (0: a free one)")
    log_dir: str = setting("", "where the services' logs go (default: a temporary folder)")
    doa_source: str = setting("sim", "DOA agents' source: sim (simulated audio) or bearings (geometric)")
    dims: int = setting(2, "localize in 2 or 3 dimensions (3 needs arrays that give elevation: three_d.toml)")

    def validate(self) -> None:
        super().validate()
        require(self.duration_s > 0, "duration_s", "must be > 0")
        require(0 <= self.port < 65536, "port", "must be a TCP port")
        require(self.doa_source in ("sim", "bearings"), "doa_source", "must be sim or bearings")
        require(self.dims in (2, 3), "dims", "must be 2 or 3")


def main(cfg: DemoConfig) -> int:
    scene = load_scene(cfg.scene)
    port = cfg.port or free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix="doanet-demo-"))
    group = ProcessGroup(log_dir)
    interrupted = False

    def _interrupt(signum: int, frame: object) -> None:
        nonlocal interrupted
        interrupted = True

    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    summary_file = log_dir / "summary.json"
    try:
        print(f"doanet demo: scene {scene.name!r}, {len(scene.robots)} robots, "
              f"{sum(len(r.sensors) for r in scene.robots)} DOA sensors, router {endpoint}; logs in {log_dir}")
        group.start_router(port, env={"DOANET_SITE": cfg.site})
        epoch_ns = time.time_ns() + int(STARTUP_S * 1e9)  # the scene starts once the services are up
        print(f"  as a picture: doanet view --connect {endpoint} --scene {cfg.scene} --scene-epoch-ns {epoch_ns}")
        extra = {"fusion": {"DOANET_DIMS": str(cfg.dims)}, "doa-agent": {"DOANET_ELEVATION": str(cfg.dims == 3)}}
        for spec in scene_graph(scene, cfg.scene, cfg.site, endpoint, epoch_ns, extra, doa_source=cfg.doa_source):
            group.start(spec)
        print(f"  starting {len(group.procs)} processes; the scene begins in {STARTUP_S:.0f} s", flush=True)
        if not _supervise(group, log_dir, lambda: time.time_ns() >= epoch_ns or interrupted):
            return 1
        watch = group.start(ProcessSpec("watch", ("watch",), {
            "DOANET_SITE": cfg.site, "DOANET_CONNECT": endpoint, "DOANET_SCENE": cfg.scene,
            "DOANET_SCENE_EPOCH_NS": str(epoch_ns), "DOANET_DURATION_S": str(cfg.duration_s),
            "DOANET_SUMMARY_JSON": str(summary_file), "DOANET_LOG_LEVEL": "WARNING"}), stdout=sys.stdout.fileno())
        if not _supervise(group, log_dir, lambda: watch.poll() is not None or interrupted):
            return 1
    finally:
        group.stop()
    if interrupted:
        print("demo: interrupted; every process stopped")
        return 130
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    return 0 if summary.get("estimates") else 1


def _supervise(group: ProcessGroup, log_dir: Path, done: Callable[[], bool]) -> bool:
    """Wait until ``done()``, restarting any service that dies; False (and a message) once one keeps dying."""
    while not done():
        for name in group.restart_dead():
            print(f"demo: {name} exited; restarted ({group.restarts[name]}x); see {log_dir}", file=sys.stderr)
        if dead := [n for n in group.dead() if n != "watch"]:
            print(f"demo: {', '.join(dead)} kept exiting; see {log_dir}", file=sys.stderr)
            return False
        time.sleep(0.2)
    return True


COMMAND = Command("demo", "run the multi-robot simulation on this machine", DemoConfig, main)
