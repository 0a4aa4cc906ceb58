"""The demo's scenes in-process: the sim audio agents' DOAs fed to the fusion core, scored like ``watch``.

``doanet demo`` runs a router, agents and the fusion as processes in real time; on two shared cores that
takes a minute a run and no two runs are alike. This script makes the same DOA frames (``SceneAudio`` ->
``DoaProcessor``, exactly what a ``--source sim`` agent computes for a block) on the agents' 10 Hz grid,
with a seed that sets the sensor noise and the grid's phase against the scene clock, caches them, and feeds
them with the true poses to ``Fusion`` (``FusionConfig`` defaults, as ``doanet fusion`` runs). The estimates
are scored by ``watch``'s own ``Table`` (ids per source, estimates more than 1 m from every source); tracks the fusion
held back (``services/fusion/contest.py``) are counted apart, with how many of them were within 1 m of a source.

    python -m benchmarks.demo_audio --scene two_sources --seeds 0 1 2 --duration-s 30
    python -m benchmarks.demo_audio --scene three_d --dims 3 --seeds 0 1 --duration-s 30
    python -m benchmarks.demo_audio --seeds 0 --trace -1 3   # per scan: each track and the bearings it took
    python -m benchmarks.demo_audio --scene three_d --dims 3 --drop 0.3   # a loaded machine: frames lost

Frames are cached under ``$TMPDIR/doanet-demo-audio`` (the audio takes a few minutes per run, the fusion
seconds). Tuning seeds are 0-3; seeds 100 on are for evaluation (``benchmarks/demos.py``).
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import math
import pickle
import tempfile
import zlib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.pipeline_scene import sensor_pose
from benchmarks.provenance import stamp
from doanet.common.counters import Counters
from doanet.common.doa.processor import DoaProcessor
from doanet.common.geometry import wrap_angle
from doanet.common.messages import Detection, DoaFrame
from doanet.common.resources import data_path
from doanet.common.scene import Scene, load_scene
from doanet.services.clients.watch import Table
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.doa_agent.detectors import published_ambiguity
from doanet.services.doa_agent.sim_audio import SceneAudio
from doanet.services.fusion.config import FusionConfig
from doanet.services.fusion.core import Fusion, FusionSettings
from doanet.services.fusion.observations import Bearings
from doanet.services.fusion.track_ids import TrackIds
from doanet.services.fusion.tracking import Track

EPOCH_NS = 1_800_000_000 * 1_000_000_000
RATE_HZ = 10.0
PROCESSING_NS = 30_000_000  # a DOA reaches the fusion this long after its block ends (analysis + zenoh)
#: ``doanet demo`` starts its services this long before the scene's epoch (``demo.STARTUP_S``): the agents
#: and the fusion run through the end of the scene's period first, and ``watch`` scores from the epoch on.
WARMUP_S = 6.0
CACHE = Path(tempfile.gettempdir()) / "doanet-demo-audio"
_PACKAGE = Path(__file__).resolve().parents[1]
# The code that makes the frames: a cached file made by other code is not reused.
_FRAME_CODE = ("common/doa", "common/acoustics.py", "services/doa_agent")


def _code_digest() -> str:
    """CRC-32 of the sources that make the frames (DOA pipeline, room simulation, the sim agent)."""
    crc = 0
    for part in _FRAME_CODE:
        path = _PACKAGE / part
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            crc = zlib.crc32(f.read_bytes(), crc)
    return f"{crc:08x}"


def scene_of(name: str) -> Scene:
    return load_scene(data_path(f"scenes/{name}.toml"), EPOCH_NS)


def _start_ns(seed: int) -> int:
    """The agents' block grid starts at a seeded phase of the scene clock (the demo's epoch is arbitrary)."""
    phase = int(np.random.default_rng(seed).integers(0, int(1e9 / RATE_HZ)))
    return EPOCH_NS - int(WARMUP_S * 1e9) + phase


def sensor_frames(scene: Scene, sensor_id: str, seed: int, duration_s: float) -> list[DoaFrame]:
    """What the sim audio agent of ``sensor_id`` publishes over ``duration_s`` (its noise seeded by ``seed``)."""
    _, spec = scene.sensor(sensor_id)
    cfg = DoaAgentConfig(sensor_id=sensor_id, source="sim")
    array = cfg.mic_array(default=spec.array)
    audio = SceneAudio(scene, sensor_id, array.positions_m, cfg.fs_hz, cfg.block_s, RATE_HZ, cfg.snr_db,
                       cfg.noise_dbfs, cfg.max_order or None, seed * 1000 + zlib.crc32(sensor_id.encode()) % 1000)
    processor = DoaProcessor(array, cfg.processing())
    ambiguity, normal = published_ambiguity(array)
    frames = []
    period = int(1e9 / RATE_HZ)
    for k in range(int((WARMUP_S + duration_s) * RATE_HZ)):
        block = audio.block_at(_start_ns(seed) + k * period)
        dets = tuple(Detection(d.azimuth_rad, d.elevation_rad, d.power_db, d.score)
                     for d in processor.process(block.samples).detections)
        frames.append(DoaFrame(sensor_id, k + 1, block.t_ns, dets, spec.sigma_rad, ambiguity, normal))
    return frames


def scene_frames(name: str, seed: int, duration_s: float) -> list[DoaFrame]:
    """Every sensor's frames, from the cache when this scene, seed and duration were made before."""
    path = CACHE / f"{name}-s{seed}-{duration_s:g}s-w{WARMUP_S:g}-{_code_digest()}.pkl"
    if path.exists():
        frames: list[DoaFrame] = pickle.loads(path.read_bytes())
        return frames
    scene = scene_of(name)
    frames = [f for r in scene.robots for s in r.sensors for f in sensor_frames(scene, s.sensor_id, seed, duration_s)]
    CACHE.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(frames))
    return frames


def fusion_settings(dims: int, **tracker: Any) -> FusionSettings:
    """The service's defaults (``doanet fusion --dims``), with tracker settings overridden for experiments."""
    settings = FusionConfig(site="demo", dims=dims).settings()
    return replace(settings, tracker=replace(settings.tracker, **tracker)) if tracker else settings


def _label(scene: Scene, bearings: Bearings, row: int, t_ns: int) -> str:
    """``sensor:source error_deg`` of one bearing (the source it points nearest to; ``?`` beyond 15 deg or
    while every source is silent)."""
    o = bearings.observations[int(bearings.obs[row])]
    off = [(abs(math.degrees(float(wrap_angle(bearings.azimuth_rad[row] - math.atan2(
        p[1] - o.position_m[1], p[0] - o.position_m[0]))))), s) for s, p in scene.active_sources(t_ns)]
    err, sid = min(off, default=(math.inf, "-"))
    return f"{o.sensor_id}:{sid if err < 15 else '?'}{err:.0f}"


def traced(fusion: Fusion, scene: Scene, window_s: tuple[float, float]) -> None:
    """Print, per scan within ``window_s`` (scene seconds from the epoch), every track (id, or ``t`` if
    tentative; the nearest source and its distance, m; sigma, m; speed, m/s; ``C`` coasting) with the
    bearings it claimed, then the free bearings. Wraps this fusion's ``tracker.step``."""
    step = fusion.tracker.step

    def show(t_ns: int, bearings: Bearings, need: int | None = None) -> list[Track]:
        out = step(t_ns, bearings, need)
        t_s = (t_ns - EPOCH_NS) / 1e9
        if not window_s[0] <= t_s <= window_s[1]:
            return out
        sources = scene.active_sources(t_ns)
        parts, taken = [], set()
        for tr in fusion.tracker.tracks:
            taken |= set(tr.rows)
            near = min(((float(np.linalg.norm(tr.position_m[:2] - p[:2])), s) for s, p in sources),
                       default=(math.nan, "-"))
            sd = math.sqrt(float(np.linalg.eigvalsh(tr.covariance_m2).max()))
            speed = float(np.linalg.norm(tr.x[tr.dims:]))
            rows = " ".join(_label(scene, bearings, r, t_ns) for r in tr.rows)
            parts.append(f"[{tr.track_id or 't'} {near[1]} {near[0]:.2f} sd {sd:.2f} v {speed:.1f}"
                         f"{' C' if tr.coasting else ''}: {rows}]")
        free = " ".join(_label(scene, bearings, r, t_ns) for r in range(len(bearings)) if r not in taken)
        print(f"{t_s:7.2f} {' '.join(parts)} free: {free}")
        return out

    fusion.tracker.step = show  # type: ignore[method-assign]


def held_errors(fusion: Fusion, scene: Scene) -> list[float]:
    """Collects, scan by scan from the epoch on, each held track's distance (m) to the nearest sounding source
    (the estimates the fusion did not publish: ``contest``). Wraps this fusion's ``tracker.step``."""
    step, errors = fusion.tracker.step, []

    def recorded(t_ns: int, bearings: Bearings, need: int | None = None) -> list[Track]:
        out = step(t_ns, bearings, need)
        sources = scene.active_sources(t_ns) if t_ns >= EPOCH_NS else []
        errors.extend(min(float(np.linalg.norm(tr.position_m - p[:tr.dims])) for _, p in sources)
                      for tr in out if tr.held and sources)
        return out

    fusion.tracker.step = recorded  # type: ignore[method-assign]
    return errors


def run(name: str, seed: int, duration_s: float, dims: int, settings: FusionSettings | None = None,
        trace_s: tuple[float, float] | None = None, drop: float = 0.0) -> dict[str, Any]:
    """The fusion on one seed's frames; ``watch``'s summary plus the far estimates' coasting flags.

    drop : probability that a DOA frame is lost (seeded by ``seed``), as a loaded machine's late frames are:
        the group closes without them (``demo_startup`` does the same to the e2e test's bearings).
    """
    scene = scene_of(name)
    frames = scene_frames(name, seed, duration_s)
    fusion = Fusion(settings or fusion_settings(dims), Counters(logging.getLogger("demo_audio")))
    if trace_s:
        traced(fusion, scene, trace_s)
    held = held_errors(fusion, scene)
    ids = TrackIds()
    table = Table(scene, io.StringIO())
    sensors = [s.sensor_id for r in scene.robots for s in r.sensors]
    block_ns = int(DoaAgentConfig().block_s * 1e9)
    events: list[tuple[int, int, Any]] = [(f.t_ns + block_ns // 2 + PROCESSING_NS, 1, f) for f in frames]
    t0, t1 = min(f.t_ns for f in frames), max(f.t_ns for f in frames)
    events += [(t, 0, sensor_pose(scene, s, k, t)) for k, t in enumerate(range(t0 - 100_000_000, t1, 33_333_333))
               for s in sensors]
    far: list[dict[str, Any]] = []
    lost = np.random.default_rng(seed + 1000)
    for arrival, kind, msg in sorted(events, key=lambda e: (e[0], e[1])):
        if kind and drop and lost.random() < drop:
            continue
        if kind:
            fusion.on_doa(msg, arrival)
        else:
            fusion.on_pose(msg)
        for em in fusion.poll():
            est = ids.relabel(em.estimates)
            if est.t_ns < EPOCH_NS:
                continue
            before = len(table.tally.errors_m)
            table.add(est, arrival)
            errors = table.tally.errors_m[before:]  # none while every source is silent
            far += [{"t_s": round(scene.scene_time(est.t_ns), 2), "err_m": round(e, 2), "coasting": s.coasting,
                     "id": (s.track_id >> 12) % 100000, "xy": [round(v, 2) for v in s.position_m[:2]],
                     "sensors": list(s.sensor_ids)}
                    for s, e in zip(est.sources, errors, strict=False) if e > 1.0]
    summary: dict[str, Any] = {**table.tally.summary(), "far": far, "held": len(held),
                               "held_within_1m": sum(e <= 1.0 for e in held)}
    summary["track_ids"] = len({i for v in table.tally.tracks.values() for i in v})
    return summary


def brief(s: dict[str, Any]) -> str:
    ids = {k: len(v) for k, v in s["tracks_per_source"].items()}
    return (f"ids/source {ids} far {s['ghost_estimates']} (coasting {sum(f['coasting'] for f in s['far'])}) "
            f"max {s['max_error_m']} mean {s['mean_error_m']} n {s['estimates']} "
            f"held {s['held']} ({s['held_within_1m']} within 1 m)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="two_sources")
    ap.add_argument("--dims", type=int, default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--drop", type=float, default=0.0, help="probability that a DOA frame is lost (loaded machine)")
    ap.add_argument("--far", action="store_true", help="list every estimate more than 1 m off")
    ap.add_argument("--json", default="", help="also save the summaries here")
    ap.add_argument("--trace", type=float, nargs=2, metavar=("FROM_S", "TO_S"),
                    help="print every scan between these scene times (s from the epoch): tracks, bearings")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="tracker settings to override (TrackerSettings fields, floats), e.g. max_speed_m_s=1e9")
    args = ap.parse_args()
    tracker = {k: float(v) for k, v in (kv.split("=", 1) for kv in args.set)}
    settings = fusion_settings(args.dims, **tracker)
    out = {}
    for seed in args.seeds:
        s = run(args.scene, seed, args.duration_s, args.dims, settings, args.trace, args.drop)
        out[seed] = s
        print(f"{args.scene} seed {seed}: {brief(s)}", flush=True)
        if args.far:
            print("   ", s["far"])
    if args.json:
        Path(args.json).write_text(json.dumps(stamp(out), indent=1))


if __name__ == "__main__":
    main()
