"""The fusion's CPU per scan at 5, 50 and 500 sensors, in-process: the pipeline benchmark's load, no zenoh.

The same layout as :mod:`benchmarks.pipeline_load` (a 20 m square site, N bearings sensors with random
positions and yaws, one source, 3 deg noise, 10 Hz DOAs, 1 Hz static poses), encoded as the publishers
encode it and pushed through the service's own ``Intake`` (decode, time bounds, sensor table, clocks,
sequence watch) into the ``Fusion`` core, which is polled once per block (``--poll-every K``: also after
every K inputs with the clock, as the service loop polls whenever its inbox runs dry, which zenoh's
sample-by-sample delivery makes every sample or two). CPU time (``time.process_time``) is split into intake
(per frame) and poll (per scan: grouping, poses, claims, the track update, births; with ``--poll-every``
the timer calls around each poll too). The first ``warmup`` seconds of message time (clock probation,
track confirmation) are not counted. ``--repeat R`` keeps, per size, the run of least CPU; ``--against REV``
measures the code at git revision REV and this tree's in turns, R runs each (the machine is shared, so a
before/after ratio means something only within one run).

    python -m benchmarks.fusion_scale [--sensors 5 50 500] [--duration 8] [--warmup 3] [--repeat R]
        [--poll-every K] [--against REV | --before JSON] [--out NAME] [--profile N]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import logging
import math
import pstats
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.pipeline_load import SITE, Layout, sensor_id
from benchmarks.provenance import revision_tree, rows_in, stamp
from doanet.common import keys
from doanet.common.codec import encode
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.fusion.config import FusionConfig
from doanet.services.fusion.core import Fusion
from doanet.services.fusion.intake import Intake
from doanet.services.fusion.seq_watch import SeqWatch
from doanet.services.runtime import Envelope

RESULTS = Path(__file__).resolve().parent / "results"
S = 1_000_000_000
RATE_HZ = 10.0
START_NS = 1_800_000_000 * S  # a fixed epoch: the run is deterministic
HOP_NS = 2_000_000  # arrival = stamp + hop + the sensor's place in the block (its publisher's puts)


@dataclass(frozen=True)
class Block:
    """One block time's envelopes: the poses (once a second), then one DOA per sensor."""

    t_ns: int
    envelopes: tuple[Envelope, ...]


def blocks(n_sensors: int, duration_s: float, seed: int = 7, start_ns: int = START_NS) -> list[Block]:
    """The encoded input of ``duration_s`` at ``RATE_HZ``, as :func:`benchmarks.pipeline_load.publish` makes it."""
    layout = Layout(n_sensors, seed=seed)
    positions, yaws = layout.sensors()
    src = layout.source()
    rng = np.random.default_rng(seed)
    period = int(S / RATE_HZ)
    out = []
    for k in range(int(duration_s * RATE_HZ)):
        t = start_ns + k * period
        env = []
        if k % round(RATE_HZ) == 0:
            for i in range(n_sensors):
                p = Pose.from_xy_yaw(positions[i, 0], positions[i, 1], yaws[i])
                msg = SensorPose(sensor_id(i), k, t, p.position_m, p.orientation_xyzw, 0.0, 0.0, "static")
                env.append(Envelope("pose", keys.pose(SITE, sensor_id(i)), encode(msg), t + HOP_NS))
        d = src - positions
        az = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - yaws + rng.normal(0, layout.sigma_rad, n_sensors))))
        for i in range(n_sensors):
            frame = DoaFrame(sensor_id(i), k + 1, t, (Detection(float(az[i]), None, 60.0, 1.0),), layout.sigma_rad)
            env.append(Envelope("doa", keys.doa(SITE, sensor_id(i)), encode(frame), t + HOP_NS + i * 20_000))
        out.append(Block(t, tuple(env)))
    return out


def service(n_sensors: int) -> tuple[Fusion, Intake]:
    """The fusion and intake the service builds with the pipeline benchmark's settings."""
    cfg = FusionConfig(site=SITE, window_s=0.06, pose_tolerance_s=1.5, max_sensors=max(64, n_sensors))
    fusion = Fusion(cfg.settings(), Counters(logging.getLogger("doanet.fusion.bench")))
    intake = Intake(fusion, cfg.intake())
    intake.seqs = SeqWatch(fusion.counters)
    return fusion, intake


def run(n_sensors: int, duration_s: float, warmup_s: float, poll_every: int = 0) -> dict[str, Any]:
    """CPU seconds of intake and poll over the counted blocks, per frame and per scan, and what came out.

    ``poll_every`` K > 0: also poll after every K inputs, with the clock (the last arrival), as the service
    does whenever its inbox runs dry (zenoh delivers a block's samples one by one); 0: once per block.
    """
    fusion, intake = service(n_sensors)
    intake_s = poll_s = 0.0
    frames = scans = 0
    errors = 0.0
    for block in blocks(n_sensors, duration_s):
        counted = block.t_ns >= START_NS + int(warmup_s * S)
        c0 = time.process_time()
        emissions, c_polls = [], 0.0
        for i, envelope in enumerate(block.envelopes):
            intake.handle(envelope)
            if poll_every and (i + 1) % poll_every == 0:
                p0 = time.process_time()
                emissions += fusion.poll(envelope.t_recv_ns)
                c_polls += time.process_time() - p0
        c1 = time.process_time()
        emissions += fusion.poll(None)
        c2 = time.process_time()
        if counted:
            intake_s, poll_s = intake_s + c1 - c0 - c_polls, poll_s + c2 - c1 + c_polls
            frames, scans = frames + len(block.envelopes), scans + len(emissions)
            errors += sum(_error_m(e.estimates.sources, n_sensors) for e in emissions)
    snap = fusion.counters.snapshot()
    return {"sensors": n_sensors, "poll_every": poll_every, "scans": scans, "frames": frames,
            "intake_us_per_frame": round(1e6 * intake_s / max(1, frames), 2),
            "poll_ms_per_scan": round(1e3 * poll_s / max(1, scans), 3),
            "cpu_ms_per_scan": round(1e3 * (intake_s + poll_s) / max(1, scans), 3),
            "cpu_share_at_10hz": round((intake_s + poll_s) / max(1e-9, scans / RATE_HZ), 3),
            "mean_error_m": round(errors / max(1, scans), 3), "tracks_at_end": len(fusion.tracker.tracks),
            "rejected": snap["rejected"], "groups": snap.get("groups", 0), "estimates": snap.get("estimates", 0)}


def _error_m(sources: Any, n_sensors: int) -> float:
    truth = Layout(n_sensors).source()
    if not sources:
        return math.nan
    return float(min(math.hypot(s.position_m[0] - truth[0], s.position_m[1] - truth[1]) for s in sources))


def profile(n_sensors: int, duration_s: float, top: int = 30) -> None:
    """cProfile of one run (cumulative and own time), printed."""
    prof = cProfile.Profile()
    prof.enable()
    run(n_sensors, duration_s, 0.0)
    prof.disable()
    for order in ("cumulative", "tottime"):
        pstats.Stats(prof).sort_stats(order).print_stats(top)


def _rows_in(tree: Path, args: argparse.Namespace) -> list[dict[str, Any]]:
    """One run per size of this benchmark on the code of ``tree`` (a fresh process), its rows."""
    rows: list[dict[str, Any]] = rows_in(tree, "benchmarks.fusion_scale", [
        "--sensors", *map(str, args.sensors), "--duration", str(args.duration), "--warmup", str(args.warmup),
        "--poll-every", str(args.poll_every)])
    return rows


def alternate(revision: str, args: argparse.Namespace) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Rows of the code at ``revision`` and of this tree, measured in turns ``repeat`` times each, the run of
    least CPU per size kept for each: on a shared machine a ratio means something only within one run.
    ``revision`` is extracted with ``git archive``; this benchmark's own files run on both."""
    root = Path(__file__).resolve().parents[1]
    runs: dict[str, list[list[dict[str, Any]]]] = {"before": [], "now": []}
    with revision_tree(revision, ("fusion_scale.py", "pipeline_load.py"), "fusion-scale-") as tmp:
        for _ in range(args.repeat):
            runs["before"].append(_rows_in(tmp, args))
            runs["now"].append(_rows_in(root, args))
    best = {k: [min((r[i] for r in v), key=lambda row: row["cpu_ms_per_scan"]) for i in range(len(args.sensors))]
            for k, v in runs.items()}
    return best["before"], best["now"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensors", type=int, nargs="+", default=[5, 50, 500])
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--repeat", type=int, default=1,
                        help="runs per size; the one of least CPU is kept (on a shared machine others only add)")
    parser.add_argument("--poll-every", type=int, default=0,
                        help="also poll (with the clock) after every K inputs, as the service does; 0: once a block")
    parser.add_argument("--profile", type=int, default=0, help="cProfile a run with this many sensors instead")
    parser.add_argument("--out", default="fusion_scale")
    parser.add_argument("--before", help="a JSON this script saved on older code: its rows kept as 'before'")
    parser.add_argument("--against", help="a git revision (e.g. main): its code and this tree's measured in turns "
                                          "(--repeat times each), its rows kept as 'before'")
    parser.add_argument("--rows", action="store_true", help=argparse.SUPPRESS)  # one run, rows printed, nothing saved
    args = parser.parse_args()
    if args.profile:
        profile(args.profile, args.duration)
        return
    if args.rows:
        print(json.dumps([run(n, args.duration, args.warmup, args.poll_every) for n in args.sensors]))
        return
    before_rows = None
    if args.against:
        before_rows, rows = alternate(args.against, args)
    else:
        rows = [min((run(n, args.duration, args.warmup, args.poll_every) for _ in range(args.repeat)),
                    key=lambda r: r["cpu_ms_per_scan"]) for n in args.sensors]
    base = rows[0]
    for row in rows:
        row["cpu_per_scan_vs_first"] = round(row["cpu_ms_per_scan"] / max(1e-9, base["cpu_ms_per_scan"]), 2)
        row["cpu_per_scan_per_sensor_vs_first"] = round(
            row["cpu_per_scan_vs_first"] * base["sensors"] / row["sensors"], 3)
    result: dict[str, Any] = {"rate_hz": RATE_HZ, "duration_s": args.duration, "warmup_s": args.warmup,
                              "repeat": args.repeat, "poll_every": args.poll_every, "rows": rows}
    if args.before or before_rows is not None:
        before = {"rows": before_rows} if before_rows is not None else json.loads(Path(args.before).read_text())
        result["before"] = {"source": f"git {args.against}, in turns" if args.against else args.before,
                            "rows": before["rows"],
                            "cpu_per_scan_before_over_now": {
                                str(b["sensors"]): round(b["cpu_ms_per_scan"] / max(1e-9, r["cpu_ms_per_scan"]), 1)
                                for b in before["rows"] for r in rows if r["sensors"] == b["sensors"]}}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(stamp(result), indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
