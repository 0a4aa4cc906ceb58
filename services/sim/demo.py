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
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import zenoh

from doanet.common import keys
from doanet.common.config import ConfigError, ServiceConfig
from doanet.common.extras import require_extra
from doanet.common.scene import Scene, check_arrays, load_scene
from doanet.common.zenoh_session import open_session
from doanet.services.sim.config import DemoConfig
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec, free_port, scene_graph

#: The services take a few seconds to start on two cores: the scene (and the watch) start after them, so the
#: speaker's first spot is not missed.
STARTUP_S = 6.0
#: On a busy machine start-up takes longer (15 s was seen at load 13): the scene's watch waits until every
#: service is up, for at most this long.
READY_TIMEOUT_S = 120.0


def main(cfg: DemoConfig) -> int:
    scene = load_scene(cfg.scene)
    check_arrays(scene)
    _check(cfg, scene)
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
        print(f"  live in Foxglove: doanet foxglove --connect {endpoint} --site {cfg.site} --scene {cfg.scene} "
              f"--scene-epoch-ns {epoch_ns}, then open ws://127.0.0.1:8765 in Foxglove (Open connection > Foxglove "
              "WebSocket) with the layout deploy/foxglove/doanet.json (needs the viz extra)")
        agent = {"DOANET_ELEVATION": str(cfg.dims == 3), **({"DOANET_SEED": str(cfg.seed)} if cfg.seed >= 0 else {})}
        extra = {"fusion": {"DOANET_DIMS": str(cfg.dims)}, "doa-agent": agent}
        specs = scene_graph(scene, cfg.scene, cfg.site, endpoint, epoch_ns, extra, doa_source=cfg.doa_source)
        for spec in specs:
            group.start(spec)
        print(f"  starting {len(group.procs)} processes; the scene begins in {STARTUP_S:.0f} s", flush=True)
        with open_session(ServiceConfig(connect=(endpoint,))) as session:
            ready = _Readiness(session, cfg.site, Counter(spec.command[0] for spec in specs))
            if not _supervise(group, log_dir, lambda: (ready() and time.time_ns() >= epoch_ns) or interrupted):
                return 1
        late_s = (time.time_ns() - epoch_ns) / 1e9
        if late_s > 1.0 and not interrupted:
            print(f"  the services took {STARTUP_S + late_s:.0f} s to start: watching from the scene's "
                  f"{late_s:.0f} s on", flush=True)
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
    if summary.get("estimates"):
        return 0
    print(f"demo: the fusion published no estimates; its log ends:\n{_tail(log_dir / 'fusion.log')}", file=sys.stderr)
    return 1


class _Readiness:
    """Whether every started service has declared its liveliness token (``doanet/{site}/alive/{role}/{id}``);
    after ``READY_TIMEOUT_S`` it stops waiting and says which are missing."""

    def __init__(self, session: zenoh.Session, site: str, expected: Counter[str]) -> None:
        self._session, self._site, self._expected = session, site, expected
        self._deadline = time.monotonic() + READY_TIMEOUT_S
        self._done = False

    def __call__(self) -> bool:
        if self._done:
            return True
        alive: Counter[str] = Counter()
        for reply in self._session.liveliness().get(keys.alive(self._site, "**"), timeout=2.0):
            if reply.ok is not None:
                alive[str(reply.ok.key_expr).split("/")[-2]] += 1  # .../alive/{role}/{id}
        missing = self._expected - alive
        if missing and time.monotonic() > self._deadline:
            print(f"demo: after {READY_TIMEOUT_S:.0f} s still waiting for {dict(missing)}; watching anyway",
                  file=sys.stderr)
        self._done = not missing or time.monotonic() > self._deadline
        return self._done


def _check(cfg: DemoConfig, scene: Scene) -> None:
    """Stop before starting anything when the demo cannot work: a missing extra, or 3-D without elevation."""
    if cfg.doa_source == "sim":
        require_extra("pyroomacoustics")
    if cfg.dims == 3:
        from doanet.common.doa.arrays import get_array

        flat = sorted({s.array for r in scene.robots for s in r.sensors if not get_array(s.array).measures_elevation})
        if flat:
            raise ConfigError(f"config key 'dims': 3-D needs arrays that give elevation; scene {cfg.scene!r} has "
                              f"{', '.join(flat)}, which do not (try --scene deploy/scenes/three_d.toml)")


def _tail(log: Path, lines: int = 4) -> str:
    """The last few lines of a child's log, indented (what it said before it stopped)."""
    try:
        text = log.read_text(errors="replace").strip().splitlines()
    except OSError:
        return f"    (no log at {log})"
    return "\n".join("    " + line for line in text[-lines:]) or "    (empty log)"


def _supervise(group: ProcessGroup, log_dir: Path, done: Callable[[], bool]) -> bool:
    """Wait until ``done()``, restarting a service that dies after it ran; False (and its log's tail) when one
    fails at start-up or keeps dying."""
    while not done():
        for name in group.restart_dead():
            print(f"demo: {name} exited; restarted ({group.restarts[name]}x); see {log_dir}", file=sys.stderr)
        if dead := [n for n in group.dead() if n != "watch"]:
            for name in dead:
                print(f"demo: {name} exited early; its log ({log_dir / (name + '.log')}) ends:\n"
                      f"{_tail(log_dir / (name + '.log'))}", file=sys.stderr)
            return False
        time.sleep(0.2)
    return True

