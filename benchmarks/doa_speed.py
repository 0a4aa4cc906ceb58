"""DOA speed: doanet vs pyroomacoustics NormMUSIC real-time factor on identical blocks, one core, STFT included.

The issue's two speed targets, per block size: doanet's real-time factor over NormMUSIC's on the same blocks
(>= 3) and doanet's real-time factor on one core (>= 1000). Blocks are cut from the accuracy benchmark's
simulated Kinect rooms (RT60 0.4 s, SNR 20 dB, noise and speech, 16 kHz): every 1 s trial block is analysed
whole, and as ten consecutive 0.1 s blocks (the doa-agent's block). doanet runs as the agent does: one
:class:`DoaProcessor` built once, each stream's blocks analysed in turn with the stream state carried from
block to block. pyroomacoustics NormMUSIC, likewise built once, runs its own STFT (nfft 512, hop 256, one
multichannel call per block) and ``locate_sources`` on the very same blocks, on the issue's planning setup
(300-3500 Hz, 1 degree grid over [-90, 90]). The process pins itself to one core (as ``taskset -c 0``)
and BLAS to one thread: OpenBLAS's
default of one thread per core of the machine, pinned to a single core, made the small matrix products of
both methods several times slower and erratic. The machine may be shared, so each round times both methods
back to back on all blocks, the ratio is taken per round, and the medians over rounds are reported (with
the load average before and after). NormMUSIC's passes evict doanet's tables and buffers from the caches, so
the interleaved rounds time doanet slower than it runs alone (measured once: 1.5 ms against 1.25 ms per 1 s
block). The real agent runs alone, so doanet is also timed in as many consecutive doanet-only rounds over the
same blocks, on the same core, right after the interleaved ones: the 1000x target is judged on that *alone*
figure, the ratio to NormMUSIC on the interleaved rounds; both are reported.

Block-for-block work is not the same: doanet computes its spatial spectrum only on blocks with direct-path
(onset) evidence and skips it on the others (a reverberant tail, noise, silence), while NormMUSIC computes its
spectrum on every block. The real-time factors are therefore those of the two methods as they run, not of
equal work per block.

    .venv/bin/python -m benchmarks.doa_speed                         # 15 rounds on core 0
    .venv/bin/python -m benchmarks.doa_speed --rounds 5              # a quick look
    .venv/bin/python -m benchmarks.doa_speed --doanet hop=256 --out-dir /tmp/hop256   # a variant

Writes ``benchmarks/results/doa_speed.json`` and ``doa_speed.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy loads BLAS
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from benchmarks.doa_accuracy import (  # noqa: E402
    ANCHOR_BAND,
    ANCHOR_HOP,
    FS_HZ,
    make_trial,
    parse_overrides,
    pra_estimator,
)
from benchmarks.provenance import stamp  # noqa: E402
from doanet.common.acoustics import add_sensor_noise  # noqa: E402
from doanet.common.doa import DoaConfig, DoaProcessor, StreamState, get_array  # noqa: E402

FloatArray = NDArray[np.float64]
BLOCK_SIZES_S = (0.1, 1.0)
Runner = Callable[[list[list[FloatArray]]], None]


def make_streams(trials: int, seed: int) -> list[FloatArray]:
    """1 s noisy reverberant Kinect blocks (4, 16000), half noise and half speech, scaled to 0.5 peak."""
    out = []
    for k, kind in enumerate(("noise", "speech")):
        rng = np.random.default_rng([seed, k])
        for _ in range(trials):
            clean, _, active = make_trial(rng, 0.4, kind)
            block = add_sensor_noise(clean, 20.0, active, rng)
            out.append(block * (0.5 / np.max(np.abs(block))))
    return out


def split(streams: list[FloatArray], block_s: float) -> list[list[FloatArray]]:
    """Every stream cut into consecutive blocks of ``block_s`` seconds."""
    n = round(block_s * FS_HZ)
    return [[s[:, i : i + n] for i in range(0, s.shape[1] - n + 1, n)] for s in streams]


def doanet_runner(config: DoaConfig) -> Runner:
    """One processor (built once, as the agent does); every stream from a fresh state, carried block to block."""
    proc = DoaProcessor(get_array("kinect"), config)

    def run(streams: list[list[FloatArray]]) -> None:
        for blocks in streams:
            state = StreamState()
            for block in blocks:
                state = proc.analyze(block, state).state

    return run


def pra_runner() -> Runner:
    """NormMUSIC on the planning setup, every frame, one multichannel STFT call per block."""
    estimate = pra_estimator("NormMUSIC", ANCHOR_BAND, ANCHOR_HOP, False)

    def run(streams: list[list[FloatArray]]) -> None:
        for blocks in streams:
            for block in blocks:
                estimate(block, np.ones(block.shape[1], dtype=bool))

    return run


def time_rounds(runners: dict[str, Runner], streams: list[list[FloatArray]], rounds: int) -> dict[str, list[float]]:
    """Real-time factor of every runner in every round (all runners back to back within a round)."""
    audio_s = sum(b.shape[1] for s in streams for b in s) / FS_HZ
    out: dict[str, list[float]] = {name: [] for name in runners}
    for run in runners.values():  # warm-up: caches, lazy imports
        run(streams[:1])
    for _ in range(rounds):
        for name, run in runners.items():
            t0 = time.perf_counter()
            run(streams)
            out[name].append(audio_s / (time.perf_counter() - t0))
    return out


def measure(trials: int, rounds: int, seed: int, config: DoaConfig) -> dict[str, object]:
    streams = make_streams(trials, seed)
    load_before = os.getloadavg()
    runners = {"doanet": doanet_runner(config), "pra_normmusic": pra_runner()}
    rows = {}
    for block_s in BLOCK_SIZES_S:
        blocks = split(streams, block_s)
        rtf = time_rounds(runners, blocks, rounds)
        alone = time_rounds({"doanet": runners["doanet"]}, blocks, rounds)["doanet"]
        ratios = np.asarray(rtf["doanet"]) / np.asarray(rtf["pra_normmusic"])
        rows[f"{block_s:g}"] = {
            "block_s": block_s,
            "rtf_rounds": rtf,
            "median_rtf": {name: float(np.median(v)) for name, v in rtf.items()},
            "median_ratio": float(np.median(ratios)),
            "min_ratio": float(np.min(ratios)),
            "doanet_alone_rtf_rounds": alone,
            "doanet_alone_median_rtf": float(np.median(alone)),
        }
        med = rows[f"{block_s:g}"]["median_rtf"]
        print(f"block {block_s:4.1f} s: interleaved: doanet {med['doanet']:7.0f}x real time  "
              f"NormMUSIC {med['pra_normmusic']:6.0f}x  ratio {np.median(ratios):5.2f} (min {np.min(ratios):.2f}); "
              f"doanet alone {np.median(alone):7.0f}x real time", flush=True)
    cpus = sorted(os.sched_getaffinity(0))
    return {"setup": {"trials": 2 * trials, "rounds": rounds, "seed": seed, "fs_hz": FS_HZ, "array": "kinect",
                      "cpus": cpus, "blas_threads": os.environ["OPENBLAS_NUM_THREADS"],
                      "load_average_1min": {"before": load_before[0], "after": os.getloadavg()[0]},
                      "doanet_config": dict(vars(config)),
                      "pra": {"nfft": 512, "hop": 256, "band_hz": ANCHOR_BAND, "grid_deg": 1.0}},
            "blocks": rows, "targets": targets(rows)}


def targets(rows: dict[str, dict]) -> dict[str, object]:
    """The issue's two speed targets per block size: >= 3x NormMUSIC's real-time factor (interleaved rounds),
    >= 1000x real time (doanet alone, as the agent runs; the interleaved figure is kept beside it)."""
    return {f"{key} s blocks": {
        "ratio_vs_normmusic": row["median_ratio"], "ratio_ge_3": row["median_ratio"] >= 3.0,
        "doanet_x_real_time_alone": row["doanet_alone_median_rtf"],
        "x_real_time_ge_1000": row["doanet_alone_median_rtf"] >= 1000.0,
        "doanet_x_real_time_interleaved": row["median_rtf"]["doanet"],
    } for key, row in rows.items()}


def plot(result: dict[str, object], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows: dict[str, dict] = result["blocks"]  # type: ignore[assignment]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for k, row in enumerate(rows.values()):
        series = (("doanet alone", row["doanet_alone_rtf_rounds"]), ("doanet interleaved", row["rtf_rounds"]["doanet"]),
                  ("pra NormMUSIC interleaved", row["rtf_rounds"]["pra_normmusic"]))
        for j, (name, vals) in enumerate(series):
            ax.scatter(np.full(len(vals), 4 * k + j), vals, s=8, color=f"C{j}", label=name if k == 0 else None)
            ax.hlines(np.median(vals), 4 * k + j - 0.3, 4 * k + j + 0.3, color=f"C{j}")
        ax.text(4 * k + 1.5, 1.3 * row["median_rtf"]["doanet"], f"{row['median_ratio']:.1f}x", ha="center")
    ax.axhline(1000.0, color="grey", ls="--", lw=0.8)
    ax.set_xticks([4 * k + 1 for k in range(len(rows))], [f"{key} s blocks" for key in rows])
    ax.set_yscale("log")
    ax.set_ylabel("real-time factor (one core)")
    ax.legend(fontsize=8)
    ax.set_title("Kinect, 16 kHz, STFT included; rounds and medians (ratio: interleaved rounds)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=10, help="1 s blocks per signal (noise, speech)")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--core", type=int, default=0, help="pin to this core (-1: no pinning)")
    parser.add_argument("--doanet", nargs="*", default=[], metavar="KEY=VALUE",
                        help="DoaConfig fields to change from the defaults, e.g. hop=256")
    parser.add_argument("--out-dir", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args()
    config = DoaConfig(**parse_overrides(args.doanet))  # type: ignore[arg-type]
    if args.core >= 0:
        os.sched_setaffinity(0, {args.core})
    result = measure(args.trials, args.rounds, args.seed, config)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    (args.out_dir / "doa_speed.json").write_text(json.dumps(stamp(result), indent=1))
    plot(result, args.out_dir / "doa_speed.png")
    print(json.dumps(result["targets"], indent=1))


if __name__ == "__main__":
    main()
