"""doanet's tracking CPU per scan against another revision's, in turns, and whether its estimates changed.

    python -m benchmarks.tracking_cpu --against main [--seeds 0] [--duration 20] [--only 1 2 3] [--repeat 3]

Each turn runs ``benchmarks.tracking``'s doanet runner (the fusion core as the service runs it) on every
scenario x seed, in a fresh process, on the code of ``REV`` (``git archive``) and then on this tree; the turn
of least CPU is kept per scenario, each side. On a shared machine a ratio means something only within one
run. The per-scan published positions of both are compared: ``max_position_diff_m`` is the largest
difference of any estimate (a scan whose track ids differ counts as infinite). Tuning seeds by default;
saves ``results/tracking_cpu.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.localization_common import RESULTS
from benchmarks.provenance import revision_tree, rows_in, stamp


def rows(only: list[int], seeds: list[int], duration_s: float) -> list[dict[str, Any]]:
    """CPU ms per scan and per-scan estimates of this process's code, per scenario (seeds pooled)."""
    from benchmarks.tracking import run_doanet
    from benchmarks.tracking_scenes import SCENARIOS, generate

    out = []
    for i in only:
        cpu, scans = [], []
        for seed in seeds:
            est, c = run_doanet(generate(SCENARIOS[i], seed, duration_s))
            cpu.append(c)
            scans += [[ids, pos.tolist()] for ids, pos in est]
        out.append({"scenario": SCENARIOS[i].name, "cpu_ms_per_scan": 1e3 * float(np.mean(cpu)), "scans": scans})
    return out


def _rows_in(tree: Path, args: argparse.Namespace) -> list[dict[str, Any]]:
    result: list[dict[str, Any]] = rows_in(tree, "benchmarks.tracking_cpu", [
        "--only", *map(str, args.only), "--seeds", *map(str, args.seeds), "--duration", str(args.duration)])
    return result


def difference_m(before: list[Any], now: list[Any]) -> float:
    """Largest difference of any published position between two runs' scans; inf where the ids differ."""
    worst = 0.0
    for (ids_b, pos_b), (ids_n, pos_n) in zip(before, now, strict=True):
        if ids_b != ids_n:
            return float("inf")
        if ids_b:
            worst = max(worst, float(np.max(np.abs(np.array(pos_b) - np.array(pos_n)))))
    return worst


def alternate(revision: str, args: argparse.Namespace) -> dict[str, Any]:
    root = Path(__file__).resolve().parents[1]
    turns: dict[str, list[list[dict[str, Any]]]] = {"before": [], "now": []}
    with revision_tree(revision, ("tracking_cpu.py",), "tracking-cpu-") as tmp:
        for _ in range(args.repeat):
            turns["before"].append(_rows_in(tmp, args))
            turns["now"].append(_rows_in(root, args))
    out: dict[str, Any] = {}
    for i, name in enumerate(r["scenario"] for r in turns["now"][0]):
        before = min(t[i]["cpu_ms_per_scan"] for t in turns["before"])
        now = min(t[i]["cpu_ms_per_scan"] for t in turns["now"])
        out[name] = {"before_ms": round(before, 3), "now_ms": round(now, 3), "now_over_before": round(now / before, 3),
                     "max_position_diff_m": difference_m(turns["before"][0][i]["scans"], turns["now"][0][i]["scans"])}
        print(f"{name:38s} {before:7.2f} -> {now:7.2f} ms/scan ({now / before:.3f})  "
              f"max diff {out[name]['max_position_diff_m']:.2e} m", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default="main", help="git revision whose code is measured in turns")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--only", type=int, nargs="+", default=list(range(7)), help="scenario indices")
    parser.add_argument("--repeat", type=int, default=3, help="turns each; the least CPU is kept")
    parser.add_argument("--out", default="tracking_cpu")
    parser.add_argument("--rows", action="store_true", help=argparse.SUPPRESS)  # one turn, printed, nothing saved
    args = parser.parse_args()
    if args.rows:
        print(json.dumps(rows(args.only, args.seeds, args.duration)))
        return
    result = {"against": args.against, "seeds": args.seeds, "duration_s": args.duration, "repeat": args.repeat,
              "scenarios": alternate(args.against, args)}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(stamp(result), indent=2))
    print(f"saved {RESULTS / args.out}.json")


if __name__ == "__main__":
    main()
