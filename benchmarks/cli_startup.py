"""CLI start-up: time of ``doanet --version``, ``doanet --help`` and every sub-command's ``--help``.

Target (issue 10): well under a second each, on this project's 2-core machine. Each command runs as a fresh
process (``python -m doanet ...``), ``--rounds`` times, interleaved so load changes hit every command alike.
Reported: the median CPU time (user + system of the child, which barely depends on how busy the machine is)
and the median and maximum wall time. The target is judged on the CPU time: on a shared machine the wall
time mostly measures the other jobs (the load average is saved beside it). Reference rows time
``python -c pass`` (the interpreter alone) and ``import numpy, scipy.optimize, zenoh`` (the least a --help
that imported the services would pay).

    python -m benchmarks.cli_startup [--rounds 15]

Saves ``benchmarks/results/cli_startup.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.provenance import stamp
from doanet import __version__
from doanet.services.cli import COMMANDS

RESULTS = Path(__file__).resolve().parent / "results"
TARGET_S = 1.0


def _cases() -> dict[str, list[str]]:
    cases = {
        "python -c pass (reference)": ["-c", "pass"],
        "import numpy, scipy.optimize, zenoh (reference)": ["-c", "import numpy, scipy.optimize, zenoh"],
        "doanet --version": ["-m", "doanet", "--version"],
        "doanet --help": ["-m", "doanet", "--help"],
    }
    for command in COMMANDS:
        cases[f"doanet {command.name} --help"] = ["-m", "doanet", *command.name.split(), "--help"]
    return cases


def _time(argv: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one run; CPU (user + system of the child) barely depends on the machine's load."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, *argv], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=15, help="runs of every command (interleaved)")
    args = parser.parse_args()
    cases = _cases()
    load_before = os.getloadavg()[0]
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, argv in cases.items():
            times[name].append(_time(argv))
    rows = {name: {"wall_median_s": statistics.median(w for w, _ in t), "wall_max_s": max(w for w, _ in t),
                   "cpu_median_s": statistics.median(c for _, c in t)} for name, t in times.items()}
    doanet_rows = {n: r for n, r in rows.items() if n.startswith("doanet")}
    worst = max(r["cpu_median_s"] for r in doanet_rows.values())
    worst_wall = max(r["wall_median_s"] for r in doanet_rows.values())
    for name, r in rows.items():
        print(f"{name:50s} CPU {r['cpu_median_s'] * 1e3:6.0f} ms   wall median {r['wall_median_s'] * 1e3:6.0f} ms"
              f"  max {r['wall_max_s'] * 1e3:6.0f} ms")
    met = worst < TARGET_S
    load = (load_before, os.getloadavg()[0])
    print(f"slowest doanet command: CPU {worst * 1e3:.0f} ms (wall {worst_wall * 1e3:.0f} ms with load average "
          f"{load[0]:.1f} -> {load[1]:.1f} on {os.cpu_count()} cores); target < {TARGET_S:.0f} s: "
          f"{'met' if met else 'NOT met'}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "cli_startup.json"
    out.write_text(json.dumps(stamp({
        "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
        "doanet": __version__, "rounds": args.rounds, "cpus": os.cpu_count(), "load_average": load,
        "target_s": TARGET_S, "slowest_doanet_cpu_median_s": worst, "slowest_doanet_wall_median_s": worst_wall,
        "target_met": met, "commands": rows}), indent=1))
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
