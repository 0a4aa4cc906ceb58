"""DOA tuning on the tuning seeds only: doanet config variants on the cases of :mod:`benchmarks.doa_accuracy`.

Every variant sees the same blocks (the trials and sensor noise of ``doa_accuracy`` with seeds 4 and 5, which
the evaluation seeds 1000/1001 never share), one 1 s block and the agent's 0.1 s stream per trial. No anchors:
this compares doanet with itself, to choose a default before the evaluation run.

    .venv/bin/python -m benchmarks.doa_tuning --variants snr_weight_power=0 snr_weight_power=1 --trials 12

Writes ``benchmarks/results/doa_tuning.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks.doa_accuracy import (
    STREAM_BLOCK_S,
    TUNING_SEEDS,
    azimuth_error_deg,
    first_error_deg,
    make_trial,
    parse_overrides,
    stream_estimator,
    summarise,
)
from benchmarks.provenance import stamp
from doanet.common.acoustics import add_sensor_noise
from doanet.common.doa import DoaConfig, DoaProcessor, get_array

KINDS = ["noise", "speech", "clap"]


def run(trials: int, rt60s: list[float], snrs: list[float], kinds: list[str], variants: list[str]) -> list[dict]:
    """Mean errors of every variant (a space-separated list of KEY=VALUE, '' for the defaults) per cell."""
    configs = {v: DoaConfig(**parse_overrides(v.split())) for v in variants}  # type: ignore[arg-type]
    procs = {v: DoaProcessor(get_array("kinect"), c) for v, c in configs.items()}
    streams = {v: stream_estimator(c, STREAM_BLOCK_S) for v, c in configs.items()}
    rows = []
    for seed in TUNING_SEEDS:
        for rt60 in rt60s:
            for kind in kinds:
                rng = np.random.default_rng([seed, int(rt60 * 1000), KINDS.index(kind)])
                cases = [make_trial(rng, rt60, kind) for _ in range(trials)]
                for snr in snrs:
                    noise_rng = np.random.default_rng([seed, int(rt60 * 1000), KINDS.index(kind), int(snr + 100)])
                    errs: dict[str, list[float]] = {v: [] for v in variants}
                    stream: dict[str, list[float]] = {v: [] for v in variants}
                    for clean, truth, active in cases:
                        block = add_sensor_noise(clean, snr, active, noise_rng)
                        block *= 0.5 / np.max(np.abs(block))
                        for v in variants:
                            errs[v].append(first_error_deg([d.azimuth_rad for d in procs[v].analyze(block).detections],
                                                           truth))
                            stream[v] += [azimuth_error_deg(a, truth) for a in streams[v](block)]
                    row = {"seed": seed, "rt60_s": rt60, "snr_db": snr, "signal": kind,
                           "block": {v: summarise(e) for v, e in errs.items()},
                           "stream": {v: {**summarise(e or [90.0]), "doas_per_trial": len(e) / trials}
                                      for v, e in stream.items()}}
                    rows.append(row)
                    print(f"seed {seed} RT60 {rt60} {snr:3.0f} dB {kind:6s} "
                          + "  ".join(f"[{v or 'default'}] {row['block'][v]['mean_deg']:5.2f}"
                                      f"/{row['stream'][v]['mean_deg']:5.2f} ({row['stream'][v]['doas_per_trial']:.1f})"
                                      for v in variants), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--rt60", type=float, nargs="+", default=[0.2, 0.4])
    parser.add_argument("--snr", type=float, nargs="+", default=[20.0, 0.0])
    parser.add_argument("--signals", nargs="+", default=KINDS, choices=KINDS)
    parser.add_argument("--variants", nargs="+", default=[""], help="each a quoted 'KEY=VALUE ...' list")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/doa_tuning.json"))
    args = parser.parse_args()
    rows = run(args.trials, args.rt60, args.snr, args.signals, args.variants)
    summary = {v or "default": {"block_mean_deg": float(np.mean([r["block"][v]["mean_deg"] for r in rows])),
                                "stream_mean_deg": float(np.mean([r["stream"][v]["mean_deg"] for r in rows]))}
               for v in args.variants}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(stamp({"setup": {"seeds": TUNING_SEEDS, "trials_per_cell": args.trials},
                                    "summary": summary, "rows": rows}), indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
