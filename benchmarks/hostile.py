"""Issue 12's "done when" run: honest robots and a hostile zenoh client on one router, as real processes.

Router, the pose and DOA agents of ``two_sources.toml`` (geometric bearings) and the fusion run as
``doanet`` subprocesses; this script is the observer and spawns the hostile client as its own process and
session. Phases, in turn:

* ``clean``: no attack (the reference);
* ``huge_frame``: a 100,000-detection frame (~7 MB) for a real sensor every second;
* ``future_pose``: a pose stamped a year ahead for a real sensor ten times a second;
* ``fast_sensor``: an extra sensor with a valid pose whose clock is 1.9 s fast, sending empty DOAs at 10 Hz;
* ``fake_ids``: 20,000 made-up sensor ids, each with a valid pose and a DOA frame.

Per phase: honest estimates per second (sources whose sensors are all real), their median error against
the scene's truth, the median age at this subscriber (arrival minus the group's time), the share of
estimates that use each attacked real sensor, and the fusion's resident memory. At the end every process
gets SIGTERM and the time each takes to exit is measured. Targets (issue 12): rate >= 80 % of clean,
accuracy kept, latency within 100 ms of clean, attacked sensors in use, memory growth < 150 MB, exits
within 2 s. Run: ``nice -n 10 .venv/bin/python -m benchmarks.hostile``; results in
``benchmarks/results/hostile.json``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from benchmarks.provenance import stamp
from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.config import ServiceConfig
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.common.scene import load_scene
from doanet.common.zenoh_session import open_session
from doanet.services.clients.status import query_status
from doanet.services.sim.launcher import ProcessGroup, scene_graph

REPO = Path(__file__).resolve().parents[1]
SCENE = REPO / "deploy" / "scenes" / "two_sources.toml"
RESULTS = REPO / "benchmarks" / "results" / "hostile.json"
SITE = "lab"
PHASE_S = {"clean": 20.0, "huge_frame": 12.0, "future_pose": 12.0, "fast_sensor": 12.0, "fake_ids": 15.0}
S = 1_000_000_000


class Observer:
    """Every estimate with its arrival time, and the fusion's RSS sampled in the background."""

    def __init__(self, session: zenoh.Session, fusion_pid: int) -> None:
        self.items: list[tuple[int, SourceEstimates]] = []
        self.rss_mb: list[tuple[float, float]] = []
        self._pid = fusion_pid
        self._stop = threading.Event()
        self._sub = session.declare_subscriber(keys.sources(SITE), self._on)
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()

    def _on(self, sample: zenoh.Sample) -> None:
        self.items.append((time.time_ns(), decode(sample.payload.to_bytes(), SourceEstimates)))

    def _sample(self) -> None:
        while not self._stop.wait(0.2):
            self.rss_mb.append((time.monotonic(), rss_mb(self._pid)))

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self._sub.undeclare()


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


class Attacker:
    """The hostile client: publishes on the site's keys like any robot could."""

    def __init__(self, session: zenoh.Session, victim: str, victim_position: tuple[float, float, float]) -> None:
        self.session, self.victim, self.victim_position = session, victim, victim_position
        self.sent: dict[str, int] = {}
        # encoded once: the attack must not cost this process (which also observes) a second per frame
        self._huge = encode(DoaFrame(victim, 10**6, time.time_ns(), tuple(Detection(0.1 * (i % 30))
                                                                          for i in range(100_000)), 0.1))

    def put(self, key: str, payload: bytes, phase: str) -> None:
        self.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)  # all of it arrives
        self.sent[phase] = self.sent.get(phase, 0) + 1

    def huge_frame(self, k: int, now: int) -> None:
        if k % 10 == 0:
            self.put(keys.doa(SITE, self.victim), self._huge, "huge_frame")

    def future_pose(self, k: int, now: int) -> None:
        pose = SensorPose(self.victim, 10**6 + k, now + 365 * 86400 * S, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        self.put(keys.pose(SITE, self.victim), encode(pose), "future_pose")

    def fast_sensor(self, k: int, now: int) -> None:
        ahead = now + int(1.9 * S)
        pose = SensorPose("rogue-fast", k, ahead, (4.0, 5.5, 1.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, "static")
        self.put(keys.pose(SITE, "rogue-fast"), encode(pose), "fast_sensor")
        self.put(keys.doa(SITE, "rogue-fast"), encode(DoaFrame("rogue-fast", k, ahead, (), 0.1)), "fast_sensor")

    def fake_ids(self, k: int, now: int) -> None:
        for i in range(k * 150, min(20_000, (k + 1) * 150)):  # 20,000 ids over ~13 s
            fake = f"fake-{i}"
            pose = SensorPose(fake, 1, now, (float(i % 8), float(i % 6), 1.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0.0, "static")
            self.put(keys.pose(SITE, fake), encode(pose), "fake_ids")
            frame = DoaFrame(fake, 1, now, (Detection(float(i % 6) - 3.0),), 0.05)
            self.put(keys.doa(SITE, fake), encode(frame), "fake_ids")


def run_phases(attacker: Attacker, phase_s: dict[str, float]) -> list[tuple[str, float, float]]:
    """Each phase for its duration, the attack ticking at 10 Hz; (phase, start, end) in time_ns/1e9."""
    spans = []
    for phase, duration in phase_s.items():
        start = time.time_ns()
        attack = getattr(attacker, phase, None)
        k = 0
        while time.time_ns() < start + duration * S:
            if attack is not None:
                attack(k, time.time_ns())
            k += 1
            time.sleep(max(0.0, start / S + k * 0.1 - time.time_ns() / S))
        spans.append((phase, start / S, time.time_ns() / S))
    return spans


def attack_process(endpoint: str, victim: str, victim_position: tuple[float, float, float],
                   phase_s: dict[str, float], out: Any) -> None:
    """The hostile client in its own process and session (spawned), so its sending never delays the
    observer's clock readings; puts (phase spans, messages sent) its results on ``out``."""
    with open_session(ServiceConfig(connect=(endpoint,))) as session:
        attacker = Attacker(session, victim, victim_position)
        spans = run_phases(attacker, phase_s)
        out.put((spans, attacker.sent))


def summarize(scene: Any, items: list[tuple[int, SourceEstimates]], start: float, end: float,
              real: set[str], victim: str) -> dict[str, Any]:
    """Honest estimates of the groups stamped in [start + 1 s, end): rate, error, age, victim's use."""
    errors, ages, with_victim, n = [], [], 0, 0
    for arrival, msg in items:
        if not start + 1.0 <= msg.t_ns / S < end:
            continue
        truths = [p for _, p in scene.active_sources(msg.t_ns)]
        honest = [s for s in msg.sources if set(s.sensor_ids) <= real]
        for src in honest:
            n += 1
            errors.append(min(float(np.linalg.norm(np.subtract(src.position_m[:2], t[:2]))) for t in truths))
            with_victim += victim in src.sensor_ids
        if honest:
            ages.append((arrival - msg.t_ns) / 1e6)
    span = end - start - 1.0
    phantom = sum(1 for _, m in items if start + 1 <= m.t_ns / S < end for s in m.sources
                  if not set(s.sensor_ids) <= real)
    return {"honest_sources_per_s": round(n / span, 2), "median_error_m": _median(errors),
            "p90_error_m": _pct(errors, 90), "median_age_ms": _median(ages), "p90_age_ms": _pct(ages, 90),
            "victim_share": round(with_victim / n, 3) if n else None, "phantom_sources": phantom}


def _median(values: list[float]) -> float | None:
    return _pct(values, 50)


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 3) if values else None


def stop_times(group: ProcessGroup) -> dict[str, float | None]:
    """SIGTERM to every process at once; seconds until each exits (None: still running after 5 s)."""
    start = time.monotonic()
    for p in group.procs.values():
        p.send_signal(signal.SIGTERM)
    out: dict[str, float | None] = {name: None for name in group.procs}
    while time.monotonic() < start + 5.0 and any(v is None for v in out.values()):
        for name, p in group.procs.items():
            if out[name] is None and p.poll() is not None:
                out[name] = round(time.monotonic() - start, 3)
        time.sleep(0.01)
    return out


def judge(phases: dict[str, dict[str, Any]], memory_growth_mb: float, exits: dict[str, float | None]) -> dict[str, Any]:
    clean = phases["clean"]
    checks: dict[str, Any] = {}
    for name, ph in phases.items():
        if name == "clean":
            continue
        rate_ok = ph["honest_sources_per_s"] >= 0.8 * clean["honest_sources_per_s"]
        err_ok = ph["median_error_m"] is not None and ph["median_error_m"] <= max(1.2 * clean["median_error_m"],
                                                                                  clean["median_error_m"] + 0.05)
        lat_ok = ph["median_age_ms"] is not None and ph["median_age_ms"] <= clean["median_age_ms"] + 100
        victim_ok = ph["victim_share"] is not None and ph["victim_share"] >= 0.8 * clean["victim_share"]
        checks[name] = {"rate": rate_ok, "accuracy": err_ok, "latency": lat_ok, "victim_in_use": victim_ok}
    checks["memory_growth_below_150_mb"] = memory_growth_mb < 150
    checks["every_process_exits_within_2_s"] = all(t is not None and t <= 2.0 for t in exits.values())
    return checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scale", type=float, default=1.0,
                        help="every phase this many times its length (the figures: 1; a check that it runs: 0.25)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    phase_s = {phase: seconds * args.scale for phase, seconds in PHASE_S.items()}
    group = ProcessGroup(Path(tempfile.mkdtemp(prefix="doanet-hostile-")))
    load_start = os.getloadavg()[0]  # the machine is shared: its load is part of every figure here
    epoch = time.time_ns()
    scene = load_scene(SCENE, epoch)
    real = {s.sensor_id for r in scene.robots for s in r.sensors}
    victim = sorted(real)[0]
    victim_pose = scene.sensor_pose(victim, epoch).position_m
    try:
        endpoint = group.start_router(timeout_s=90.0)  # a loaded machine starts Python slowly
        for spec in scene_graph(scene, str(SCENE), SITE, endpoint, epoch, {"fusion": {"DOANET_LOG_LEVEL": "WARNING"}},
                                doa_source="bearings"):
            group.start(spec)
        with open_session(ServiceConfig(connect=(endpoint,))) as session:
            observer = Observer(session, group.procs["fusion"].pid)
            deadline = time.monotonic() + 60
            while not observer.items and time.monotonic() < deadline:
                time.sleep(0.1)
            time.sleep(3.0)  # tracks confirmed before the clean reference starts
            ctx = multiprocessing.get_context("spawn")  # zenoh breaks after fork
            results = ctx.Queue()
            hostile = ctx.Process(target=attack_process, args=(endpoint, victim, victim_pose, phase_s, results))
            hostile.start()
            spans, sent = results.get(timeout=sum(phase_s.values()) + 120)
            hostile.join(30)
            time.sleep(3.0)  # the fusion's backlog, if any, drains before its counters are read
            status = next(iter(query_status(session, SITE, "fusion")), {})
            observer.close()
        dead = group.dead()
        exits = stop_times(group)
    finally:
        group.stop()
    phases = {name: summarize(scene, observer.items, a, b, real, victim) for name, a, b in spans}
    clean_end = spans[0][2]
    rss_clean = max(r for t, r in observer.rss_mb if t <= time.monotonic()) if observer.rss_mb else float("nan")
    rss_at_clean = [r for t, r in observer.rss_mb][: max(1, int(phase_s["clean"] / 0.2))]
    base = float(np.nanmax(rss_at_clean)) if rss_at_clean else float("nan")
    growth = round(rss_clean - base, 1)
    result = {"scene": SCENE.name, "victim": victim, "phase_s": phase_s, "phases": phases,
              "fusion_rss_mb": {"end_of_clean": round(base, 1), "max": round(rss_clean, 1), "growth": growth},
              "stop_after_sigterm_s": exits, "died_during_run": dead, "clean_end_s": clean_end,
              "attacker_sent": sent, "fusion_received": status.get("received"),
              "fusion_rejected": status.get("rejected"), "fusion_sensors_expired": status.get("sensors_expired"),
              "load_average_1min": {"start": load_start, "end": os.getloadavg()[0]},
              "fusion_clock_offset_ms": status.get("clock_offset_ms"),
              "fusion_known_sensors": status.get("known_sensors"), "fusion_errors": {
                  k: v for k, v in status.items() if k.startswith("errors_")}}
    result["targets_met"] = judge(phases, growth, exits)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(stamp(result), indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
