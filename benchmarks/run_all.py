"""``make bench``: every benchmark the README quotes, one after the other (they share the machine's two cores;
hours in all, most of it the localization and DOA accuracy runs).

Left out, as investigations rather than figures: ``doa_tuning`` (the tuning seeds' sweeps),
``localization_exact_ml`` (needs an older checkout to compare with), ``demo_audio`` (``demos --in-process``
runs it on the evaluation seeds) and the pipeline's helper modules. ``pipeline`` and ``hostile`` want the
machine to themselves.

Each script prints its figures and saves JSON (and PNG) under ``benchmarks/results/``. ``--quick`` runs
each with small counts, to check they work, and puts the saved results back as they were afterwards:
the figures kept in the repository come from full runs.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FULL: list[list[str]] = [
    ["localization_accuracy"],
    ["localization_speed"],
    ["localization_multi"],
    ["localization_near"],
    ["doa_speed"],
    ["doa_accuracy"],
    ["doa_conditions"],
    ["pose_speed"],
    ["pose_detect"],
    ["pose_detect", "--seed", "2"],
    ["pose_detect", "--seed", "4"],
    ["calibration"],
    ["pipeline"],
    ["fusion_scale", "--repeat", "6", "--against", "8833d4f"],  # the code before the scan work, in turns
    ["fusion_scale", "--repeat", "4", "--poll-every", "1", "--against", "8833d4f", "--out", "fusion_scale_service"],
    ["fusion_loop", "--duration", "10", "--warmup", "4", "--repeat", "2", "--no-freeze", "--feeder", "both"],
    ["hostile"],
    ["tracking", "--seeds", "100", "101", "102", "--duration", "60"],
    ["tracking_cpu", "--against", "61638aa", "--seeds", "0", "1"],  # the code before the stacked update, in turns
    ["demos", "--in-process"],
    ["demo_startup"],
    ["cli_startup"],
]
QUICK: dict[str, list[str]] = {
    "localization_accuracy": ["--trials", "50"],
    "localization_speed": ["--scenes", "20"],
    "localization_multi": ["--scenes", "20", "--sim6-trials", "3"],
    "localization_near": ["--trials", "20"],
    "doa_speed": ["--rounds", "3"],
    "doa_accuracy": ["--trials", "3", "--rt60", "0.4", "--snr", "20"],
    "doa_conditions": ["--trials", "1", "--signals", "noise"],
    "pose_speed": ["--frames", "30"],
    "pose_detect": ["--frames", "1"],
    "calibration": ["--bearing-stops", "10", "--audio-stops", "3"],
    "pipeline": ["--sensors", "50", "--duration", "5"],
    "fusion_scale": ["--sensors", "5", "50", "--duration", "5", "--warmup", "2", "--repeat", "1"],
    "fusion_loop": ["--sensors", "50", "--duration", "5", "--warmup", "2", "--repeat", "1"],
    "hostile": ["--scale", "0.25"],
    "tracking": ["--quick"],
    "tracking_cpu": ["--only", "1", "--duration", "3", "--repeat", "1"],
    "demos": ["--duration-s", "8", "--no-real"],
    "demo_startup": ["--seeds", "0"],
    "cli_startup": ["--rounds", "2"],
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="small counts: check that every benchmark runs")
    parser.add_argument("only", nargs="*", help="run only these benchmarks")
    args = parser.parse_args()
    results = Path(__file__).resolve().parent / "results"
    keep = Path(tempfile.mkdtemp(prefix="doanet-results-"))
    if args.quick:
        shutil.copytree(results, keep, dirs_exist_ok=True)
    try:
        return run(args.only, args.quick)
    finally:
        if args.quick:
            shutil.rmtree(results)
            shutil.copytree(keep, results)
        shutil.rmtree(keep, ignore_errors=True)


def run(only: list[str], quick: bool) -> int:
    failed = []
    for name, *extra in FULL:
        if only and name not in only:
            continue
        cmd = [sys.executable, "-m", f"benchmarks.{name}", *extra, *(QUICK[name] if quick else [])]
        print(f"\n=== {' '.join(cmd[2:])}", flush=True)
        start = time.monotonic()
        if subprocess.run(cmd).returncode != 0:
            failed.append(name)
        print(f"=== {name}: {time.monotonic() - start:.0f} s", flush=True)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
