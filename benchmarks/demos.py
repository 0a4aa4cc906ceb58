"""The README's demo figures: ``doanet demo`` run for real (every process, simulated audio), summarised.

Each run is ``doanet demo --scene S --duration-s D --seed K`` (the DOA agents' noise seed; the rest of
what differs between runs is timing: which blocks the agents make in time on a busy machine). The demo's
own summary (``watch``: estimates, ids seen on each source within 1 m, estimates more than 1 m from every
sounding source, mean/max error) is kept per run, with the machine's load average, in
``results/demos.json``. ``--in-process`` adds the same scenes through ``benchmarks/demo_audio.py`` (the
sim audio agents' DOAs fed to the fusion core, no processes, no timing) on the same seeds.

    python -m benchmarks.demos               # default x 2, two_sources x 3, three_d (--dims 3) x 2, seeds 100-102
    python -m benchmarks.demos --in-process  # and the in-process figures for the same seeds

Seeds 100 and up are evaluation seeds: the fusion was tuned on ``demo_audio`` seeds 0-3 only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.provenance import stamp
from doanet.common.resources import data_path

RESULTS = Path(__file__).resolve().parent / "results"
RUNS = (("default", 2, (100, 101)), ("two_sources", 2, (100, 101, 102)), ("three_d", 3, (100, 101)))


def real_run(scene: str, dims: int, seed: int, duration_s: float) -> dict[str, Any]:
    """One ``doanet demo`` run; its summary (``watch``'s) with the load average before and after."""
    log_dir = Path(tempfile.mkdtemp(prefix=f"doanet-demos-{scene}-{seed}-"))
    load_before = os.getloadavg()[0]
    cmd = [sys.executable, "-m", "doanet", "demo", "--scene", str(data_path(f"scenes/{scene}.toml")),
           "--dims", str(dims), "--duration-s", str(duration_s), "--seed", str(seed), "--log-dir", str(log_dir)]
    env = {k: v for k, v in os.environ.items() if not k.startswith("DOANET_")}
    t0 = time.monotonic()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=duration_s + 180)
    (log_dir / "demo.out").write_text(proc.stdout + proc.stderr)  # the table watch printed, for a far estimate
    summary_file = log_dir / "summary.json"
    summary: dict[str, Any] = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    summary.update({"scene": scene, "dims": dims, "seed": seed, "duration_s": duration_s, "exit": proc.returncode,
                    "wall_s": round(time.monotonic() - t0, 1), "load_before": round(load_before, 2),
                    "load_after": round(os.getloadavg()[0], 2), "log_dir": str(log_dir)})
    return summary


def in_process_run(scene: str, dims: int, seed: int, duration_s: float) -> dict[str, Any]:
    from benchmarks import demo_audio

    summary = demo_audio.run(scene, seed, duration_s, dims)
    summary["far"] = len(summary["far"])  # the count; demo_audio --far lists them
    summary.update({"scene": scene, "dims": dims, "seed": seed, "duration_s": duration_s})
    return summary


def line(s: dict[str, Any]) -> str:
    ids = {k: len(v) for k, v in (s.get("tracks_per_source") or {}).items()}
    return (f"{s['scene']} seed {s['seed']}: ids per source {ids}, estimates > 1 m off {s.get('ghost_estimates')} "
            f"of {s.get('estimates')}, mean {s.get('mean_error_m')} m, max {s.get('max_error_m')} m"
            + (f", load {s['load_before']}->{s['load_after']}" if "load_before" in s else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--in-process", action="store_true", help="also the in-process figures (demo_audio)")
    ap.add_argument("--no-real", action="store_true", help="skip the real demo runs")
    ap.add_argument("--out", default=str(RESULTS / "demos.json"))
    args = ap.parse_args()
    out: dict[str, Any] = {"command": " ".join(sys.argv), "real": [], "in_process": []}
    for scene, dims, seeds in RUNS:
        for seed in seeds:
            if not args.no_real:
                out["real"].append(real_run(scene, dims, seed, args.duration_s))
                print("real      ", line(out["real"][-1]), flush=True)
            if args.in_process:
                out["in_process"].append(in_process_run(scene, dims, seed, 30.0))
                print("in-process", line(out["in_process"][-1]), flush=True)
    Path(args.out).write_text(json.dumps(stamp(out), indent=1) + "\n")
    print(f"saved {args.out}")


if __name__ == "__main__":
    main()
