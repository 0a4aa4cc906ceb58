"""DOA accuracy and speed: doanet vs pyroomacoustics NormMUSIC and SRP-PHAT on identical simulated signals.

Kinect array (thesis Table 6.1) at 16 kHz in a 6 x 5 x 3 m shoebox (pyroomacoustics image sources, absorption
from RT60 by inverse Sabine). Per trial: array at a random position (0.8-1.6 m high) and yaw, source 1-4 m
away at the array's height, azimuth uniform in [-80, 80] degrees (front half-plane), both >= 0.3 m from the
walls; a 1 s block with the source starting at 0.1 s (noise: 0.5 s white burst; clap; speech: espeak-ng or
the fallback model, 0.9 s). White sensor noise at each SNR is added to the same reverberant signals. Anchors,
each from one multichannel STFT call per block, 1 degree grid over [-90, 90]: pyroomacoustics NormMUSIC and
SRP-PHAT on doanet's band and frame plan (300-7800 Hz, nfft 512, hop 128) fed only the frames in which the
source is active (an oracle selection, generous to the anchor: doanet has to find its frames itself), the
strongest fair configuration; and both on the issue's planning setup (300-3500 Hz, hop 256, every frame) as
a second row. Targets are judged against the better of the two same-band anchors in each condition.

Seeds. The onset parameters were tuned on seeds 4 and 5 (:data:`TUNING_SEEDS`); the reported run uses the
evaluation seed :data:`EVALUATION_SEED`, which no tuning ever saw.
doanet is also run as the doa-agent runs it: the same 1 s signal streamed as ten 0.1 s blocks with the state
carried from block to block (``doanet_stream``). Blocks without direct-path evidence give no DOA, so that row
reports the error of every DOA published and how many there were per trial, not a per-trial error.

    .venv/bin/python -m benchmarks.doa_accuracy --trials 20        # the full run (evaluation seed, minutes)
    .venv/bin/python -m benchmarks.doa_accuracy --trials 5         # a quick look
    .venv/bin/python -m benchmarks.doa_accuracy --rt60 0.4 --doanet hop=256 --out-dir /tmp/hop256  # a variant

Writes ``benchmarks/results/doa_accuracy.json`` and ``doa_accuracy.png``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

import numpy as np
import pyroomacoustics as pra
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from benchmarks.provenance import stamp
from doanet.common.acoustics import Room, SimSource, add_sensor_noise, make_signal, simulate_array
from doanet.common.doa import DoaConfig, DoaProcessor, StreamState, get_array

FloatArray = NDArray[np.float64]
FS_HZ = 16000
ROOM_M = (6.0, 5.0, 3.0)
BLOCK_S = 1.0
STREAM_BLOCK_S = 0.1  # the doa-agent's block
ONSET_S = 0.1
PRA_NFFT = 512
ANCHOR_BAND = (300.0, 3500.0)  # the planning setup's band (second-row anchors)
ANCHOR_HOP = 256
TUNING_SEEDS = (4, 5)  # the onset parameters were swept on these
EVALUATION_SEED = 1000  # the reported run: never used for tuning
Estimator = Callable[[FloatArray, NDArray[np.bool_]], float]  # (block, active samples) -> azimuth rad


def make_trial(rng: np.random.Generator, rt60_s: float, kind: str) -> tuple[FloatArray, float, NDArray[np.bool_]]:
    """Noise-free reverberant block (4, 16000), true azimuth (rad, sensor frame) and active-sample mask."""
    size = np.asarray(ROOM_M)
    while True:
        pos = np.array([rng.uniform(0.3, size[0] - 0.3), rng.uniform(0.3, size[1] - 0.3), rng.uniform(0.8, 1.6)])
        yaw, az, dist = rng.uniform(-np.pi, np.pi), np.deg2rad(rng.uniform(-80, 80)), rng.uniform(1.0, 4.0)
        src = pos + dist * np.array([np.cos(yaw + az), np.sin(yaw + az), 0.0])
        if np.all(src > 0.3) and np.all(src < size - 0.3):
            break
    sig = make_signal(kind, FS_HZ, 0.5 if kind == "noise" else 0.9, rng)
    quat = Rotation.from_euler("z", yaw).as_quat()
    x = simulate_array(Room(ROOM_M, rt60_s), get_array("kinect").positions_m, pos, quat,
                       [SimSource((src[0], src[1], src[2]), sig, ONSET_S)], BLOCK_S, FS_HZ, snr_db=None)
    active = np.zeros(x.shape[1], dtype=bool)
    start = int(ONSET_S * FS_HZ)
    active[start : start + sig.size] = np.abs(sig[: x.shape[1] - start]) > 0
    return x, float(az), active


def pra_estimator(name: str, band: tuple[float, float], hop: int, active_frames: bool,
                  num_src: int = 1) -> Callable[[FloatArray, NDArray[np.bool_]], list[float]]:
    """pyroomacoustics DOA object built once; each call runs one multichannel STFT and ``locate_sources``.

    With ``active_frames`` only the STFT frames whose centre sample is active are given to it.
    """
    mics_2d = get_array("kinect").positions_m[:, :2].T
    grid = np.deg2rad(np.arange(-90.0, 91.0))
    doa = pra.doa.algorithms[name](mics_2d, FS_HZ, PRA_NFFT, c=343.0, num_src=num_src, azimuth=grid)

    def estimate(block: FloatArray, active: NDArray[np.bool_]) -> list[float]:
        spec = pra.transform.stft.analysis(block.T, PRA_NFFT, hop)  # (frames, bins, channels), one call
        if active_frames:
            centres = np.arange(spec.shape[0]) * hop + PRA_NFFT // 2
            keep = active[np.minimum(centres, active.size - 1)]
            spec = spec[keep] if keep.sum() >= 2 else spec
        doa.locate_sources(np.transpose(spec, (2, 1, 0)), freq_range=list(band), num_src=num_src)
        return [float(a) for a in np.atleast_1d(doa.azimuth_recon)]

    return estimate


def anchors(band: tuple[float, float], hop: int, num_src: int = 1) -> dict[str, Callable[..., list[float]]]:
    """The four pyroomacoustics anchors: NormMUSIC and SRP-PHAT, same band/plan (active frames) and planning."""
    return {
        "pra_normmusic": pra_estimator("NormMUSIC", band, hop, True, num_src),
        "pra_srp": pra_estimator("SRP", band, hop, True, num_src),
        "pra_normmusic_planning": pra_estimator("NormMUSIC", ANCHOR_BAND, ANCHOR_HOP, False, num_src),
        "pra_srp_planning": pra_estimator("SRP", ANCHOR_BAND, ANCHOR_HOP, False, num_src),
    }


SAME_BAND_ANCHORS = ("pra_normmusic", "pra_srp")


def doanet_estimator(config: DoaConfig) -> Estimator:
    proc = DoaProcessor(get_array("kinect"), config)

    def estimate(block: FloatArray, active: NDArray[np.bool_]) -> list[float]:
        return [d.azimuth_rad for d in proc.analyze(block).detections]  # no detection scores as 90 degrees

    return estimate


def stream_estimator(config: DoaConfig, block_s: float) -> Callable[[FloatArray], list[float]]:
    """Every azimuth the agent would publish for one trial, streaming blocks of ``block_s`` with state."""
    proc = DoaProcessor(get_array("kinect"), config)
    n = round(block_s * config.fs_hz)

    def estimate(signal: FloatArray) -> list[float]:
        proc.state = StreamState()
        found = []
        for start in range(0, signal.shape[1] - n + 1, n):
            dets = proc.process(signal[:, start : start + n]).detections
            found += [dets[0].azimuth_rad] if dets else []
        return found

    return estimate


def azimuth_error_deg(estimate_rad: float, truth_rad: float) -> float:
    if not np.isfinite(estimate_rad):
        return 90.0
    return float(np.rad2deg(abs(np.angle(np.exp(1j * (estimate_rad - truth_rad))))))


def first_error_deg(estimates_rad: list[float], truth_rad: float) -> float:
    """Error of the first (strongest) estimate; 90 degrees when there is none."""
    return azimuth_error_deg(estimates_rad[0], truth_rad) if estimates_rad else 90.0


def summarise(errors: list[float]) -> dict[str, float]:
    """Mean, its standard error (sample std / sqrt(n)), median, p90 and share within 5 degrees of errors (deg)."""
    e = np.asarray(errors)
    sem = float(e.std(ddof=1) / np.sqrt(e.size)) if e.size > 1 else float("nan")
    return {"mean_deg": float(e.mean()), "sem_deg": sem, "median_deg": float(np.median(e)),
            "p90_deg": float(np.percentile(e, 90)), "within_5deg": float(np.mean(e <= 5.0)), "n": int(e.size)}


def parse_overrides(items: list[str]) -> dict[str, object]:
    """``KEY=VALUE`` pairs for :class:`DoaConfig` fields (numbers parsed as such), e.g. ``hop=256``."""
    types = {f.name: type(f.default) for f in fields(DoaConfig)}
    out: dict[str, object] = {}
    for item in items:
        key, _, value = item.partition("=")
        if key not in types or not value:
            raise SystemExit(f"--doanet {item!r}: expected KEY=VALUE with KEY one of {sorted(types)}")
        kind = types[key]
        if kind is tuple:  # comma-separated numbers; "none" for an empty tuple
            out[key] = () if value == "none" else tuple(float(v) for v in value.split(","))
        else:
            out[key] = kind(value)
    return out


def run(trials: int, rt60s: list[float], snrs: list[float], kinds: list[str], seed: int,
        config: DoaConfig | None = None) -> dict[str, object]:
    config = config or DoaConfig()
    methods: dict[str, Callable[..., list[float]]] = {"doanet": doanet_estimator(config),
                                                      **anchors(config.band_hz, config.hop)}
    streamed = stream_estimator(config, STREAM_BLOCK_S)
    seconds = dict.fromkeys(methods, 0.0)
    conditions = []
    n_blocks = 0
    for rt60 in rt60s:
        for kind in kinds:
            rng = np.random.default_rng([seed, int(rt60 * 1000), kinds.index(kind)])
            cases = [make_trial(rng, rt60, kind) for _ in range(trials)]
            for snr in snrs:
                errors: dict[str, list[float]] = {m: [] for m in methods}
                stream_errors: list[float] = []
                noise_rng = np.random.default_rng([seed, int(rt60 * 1000), kinds.index(kind), int(snr + 100)])
                for clean, truth, active in cases:
                    block = add_sensor_noise(clean, snr, active, noise_rng)
                    block *= 0.5 / np.max(np.abs(block))
                    n_blocks += 1
                    for name, est in methods.items():
                        t0 = time.perf_counter()
                        az = est(block, active)
                        seconds[name] += time.perf_counter() - t0
                        errors[name].append(first_error_deg(az, truth))
                    stream_errors += [azimuth_error_deg(az, truth) for az in streamed(block)]
                row = {"rt60_s": rt60, "snr_db": snr, "signal": kind,
                       "methods": {m: summarise(e) for m, e in errors.items()},
                       "doanet_stream": {**summarise(stream_errors or [90.0]),
                                         "doas_per_trial": len(stream_errors) / len(cases)}}
                conditions.append(row)
                means = "  ".join(f"{m}={row['methods'][m]['mean_deg']:5.2f}" for m in methods)  # type: ignore[index]
                stream = row["doanet_stream"]
                print(f"RT60 {rt60:.1f} s  SNR {snr:4.0f} dB  {kind:6s}  mean error: {means}  "
                      f"stream={stream['mean_deg']:5.2f} ({stream['doas_per_trial']:.1f} DOAs/trial)", flush=True)
    rtf = {m: n_blocks * BLOCK_S / max(s, 1e-12) for m, s in seconds.items()}
    return {"setup": {"trials": trials, "trials_per_cell": trials, "seed": seed, "tuning_seeds": TUNING_SEEDS,
                      "fs_hz": FS_HZ, "sem": "sem_deg: standard error of the mean, sample std / sqrt(n)",
                      "anchors": {"same_band": {"band_hz": config.band_hz, "nfft": PRA_NFFT, "hop": config.hop,
                                                "frames": "active (oracle)"},
                                  "planning": {"band_hz": ANCHOR_BAND, "nfft": PRA_NFFT, "hop": ANCHOR_HOP,
                                               "frames": "all"}}, "room_m": ROOM_M, "array": "kinect",
                      "doanet_config": dict(vars(config)),
                      "speech_source": "espeak-ng" if shutil.which("espeak-ng") else "synthetic fallback"},
            "conditions": conditions, "real_time_factor": rtf, "targets": check_targets(conditions, rtf)}


def check_targets(conditions: list[dict[str, object]], rtf: dict[str, float]) -> dict[str, object]:
    """The issue's targets against the better same-band anchor: never worse; <= 1/2 of it at RT60 0.4 s."""
    worse, ratios = [], {}
    for c in conditions:
        m = c["methods"]
        ours = m["doanet"]["mean_deg"]  # type: ignore[index]
        best = min(m[a]["mean_deg"] for a in SAME_BAND_ANCHORS)  # type: ignore[index]
        name = f"RT60 {c['rt60_s']} SNR {c['snr_db']} {c['signal']}"
        if ours > best:
            worse.append(name)
        if c["rt60_s"] == 0.4:
            ratios[name] = ours / max(best, 1e-9)
    return {"anchor": "best of pra NormMUSIC and SRP-PHAT on doanet's band and frame plan, active frames",
            "never_worse": not worse, "worse_conditions": worse, "ratio_at_rt60_0.4": ratios,
            "half_at_rt60_0.4": bool(ratios) and max(ratios.values()) <= 0.5,
            "over_half_at_rt60_0.4": [k for k, v in ratios.items() if v > 0.5], "doanet_rtf": rtf["doanet"]}


def plot(result: dict[str, object], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds: list[dict] = result["conditions"]  # type: ignore[assignment]
    rt60s = sorted({c["rt60_s"] for c in conds})
    kinds = list(dict.fromkeys(c["signal"] for c in conds))
    fig, axes = plt.subplots(len(rt60s), len(kinds), figsize=(4 * len(kinds), 3 * len(rt60s)), squeeze=False)
    for i, rt in enumerate(rt60s):
        for j, kind in enumerate(kinds):
            ax = axes[i][j]
            rows = sorted((c for c in conds if c["rt60_s"] == rt and c["signal"] == kind), key=lambda c: c["snr_db"])
            for m in rows[0]["methods"]:
                ax.plot([c["snr_db"] for c in rows], [c["methods"][m]["mean_deg"] for c in rows], "o-", label=m)
            ax.plot([c["snr_db"] for c in rows], [c["doanet_stream"]["mean_deg"] for c in rows], "s--",
                    label="doanet_stream (0.1 s blocks, per DOA)")
            ax.set_title(f"RT60 {rt} s, {kind}")
            ax.set_xlabel("SNR [dB]")
            ax.set_ylabel("mean |error| [deg]")
            ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7)
    rtf: dict[str, float] = result["real_time_factor"]  # type: ignore[assignment]
    fig.suptitle("Kinect DOA in a 6x5x3 m room; real-time factor: "
                 + ", ".join(f"{k} {v:.0f}x" for k, v in rtf.items()), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED, help="evaluation seed (tuning used 4, 5)")
    parser.add_argument("--rt60", type=float, nargs="+", default=[0.2, 0.4, 0.6])
    parser.add_argument("--snr", type=float, nargs="+", default=[30.0, 20.0, 10.0, 0.0])
    parser.add_argument("--signals", nargs="+", default=["noise", "speech", "clap"])
    parser.add_argument("--doanet", nargs="*", default=[], metavar="KEY=VALUE",
                        help="DoaConfig fields to change from the defaults, e.g. hop=256 band_hz=300,6000")
    parser.add_argument("--out-dir", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args()
    config = DoaConfig(**parse_overrides(args.doanet))  # type: ignore[arg-type]
    result = run(args.trials, args.rt60, args.snr, args.signals, args.seed, config)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    (args.out_dir / "doa_accuracy.json").write_text(json.dumps(stamp(result), indent=1))
    plot(result, args.out_dir / "doa_accuracy.png")
    print(json.dumps({"real_time_factor": result["real_time_factor"], "targets": result["targets"]}, indent=1))


if __name__ == "__main__":
    main()
