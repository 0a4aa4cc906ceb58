"""DOA in the conditions real rooms add (issue 14, item 3): doanet vs the pyroomacoustics anchors.

Kinect array, 6 x 5 x 3 m room at RT60 0.4 s, 16 kHz, noise bursts and speech, 1 s blocks with the source
starting at 0.1 s, white sensor noise at 20 dB unless the condition says otherwise. Conditions:

* ``height``: the source -0.6 to +0.8 m above or below the array (elsewhere it is at the array's height);
* ``near``: the source 0.3-1 m away (near field of a 23 cm array; elsewhere 1-4 m);
* ``gain``, ``phase``, ``position``: each mic's gain off by up to +-1.5 dB, its phase by up to +-5 degrees
  (frequency-independent), its position by up to +-2 mm per axis (simulated at the true positions, analysed
  with the nominal ones);
* ``babble_10/5/0``: six other talkers at random places in the room (>= 1 m from the array), summed, at 10,
  5 and 0 dB below the source over its active samples, plus the 20 dB sensor noise;
* ``two_sources``: two simultaneous sources of the same kind 30-90 degrees apart, both methods asked for two
  DOAs (doanet as the agent runs, ``max_sources=2``); the error is that of the best pairing, a missing DOA
  scoring 90 degrees, and ``all_within_10deg`` the share of trials with both found.

In the one-source conditions doanet is also run as the agent runs (``max_sources=2``) and
``doanet_second_doa_rate`` is the share of trials in which it reported a second, spurious DOA (the cost of
finding the second of two sources; the anchors are always asked for the given number). Every cell reports
its mean error's standard error (``sem_deg``).

Anchors as in :mod:`benchmarks.doa_accuracy` (same band and frame plan, active frames; and the planning
setup). Evaluation seed only (:data:`~benchmarks.doa_accuracy.EVALUATION_SEED` + 1: tuning never saw it; the
two-source rule of :mod:`common.doa.multi` was tuned on this benchmark's cases with seeds 4 and 5).

    .venv/bin/python -m benchmarks.doa_conditions --trials 20     # the reported run (about 20 min on a busy machine)
    .venv/bin/python -m benchmarks.doa_conditions --seed 4 --trials 15 --conditions two_sources   # tuning

Writes ``benchmarks/results/doa_conditions.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from benchmarks.doa_accuracy import (
    EVALUATION_SEED,
    FS_HZ,
    ONSET_S,
    ROOM_M,
    SAME_BAND_ANCHORS,
    anchors,
    azimuth_error_deg,
    summarise,
)
from benchmarks.provenance import stamp
from doanet.common.acoustics import Room, SimSource, add_sensor_noise, make_signal, simulate_array
from doanet.common.doa import DoaConfig, DoaProcessor, get_array

FloatArray = NDArray[np.float64]
CONDITIONS = ("height", "near", "gain", "phase", "position", "babble_10", "babble_5", "babble_0", "two_sources")
RT60_S = 0.4
SNR_DB = 20.0


def place(rng: np.random.Generator, cond: str) -> tuple[FloatArray, float, list[tuple[FloatArray, float]]]:
    """Array position, yaw and the sources (world position, sensor-frame azimuth) of one trial."""
    size = np.asarray(ROOM_M)
    n_src = 2 if cond == "two_sources" else 1
    while True:
        pos = np.array([rng.uniform(0.5, size[0] - 0.5), rng.uniform(0.5, size[1] - 0.5), rng.uniform(0.8, 1.6)])
        yaw = rng.uniform(-np.pi, np.pi)
        az = [np.deg2rad(rng.uniform(-80, 80))]
        if n_src == 2:
            sep = np.deg2rad(rng.uniform(30, 90)) * rng.choice([-1, 1])
            if abs(az[0] + sep) > np.deg2rad(80):
                continue
            az.append(az[0] + sep)
        dist = rng.uniform(0.3, 1.0, n_src) if cond == "near" else rng.uniform(1.0, 4.0, n_src)
        dz = rng.uniform(-0.6, 0.8) if cond == "height" else 0.0
        srcs = [pos + d * np.array([np.cos(yaw + a), np.sin(yaw + a), 0.0]) + [0, 0, dz]
                for a, d in zip(az, dist, strict=True)]
        if all(np.all(s > 0.3) and np.all(s < size - 0.3) for s in srcs):
            return pos, yaw, [(s, float(a)) for s, a in zip(srcs, az, strict=True)]


def mismatch(x: FloatArray, cond: str, rng: np.random.Generator) -> FloatArray:
    """Per-mic gain (+-1.5 dB) or frequency-independent phase (+-5 deg) error on signals (n_mics, n)."""
    if cond == "gain":
        return x * 10.0 ** (rng.uniform(-1.5, 1.5, (x.shape[0], 1)) / 20.0)
    if cond == "phase":
        spec = np.fft.rfft(x, axis=1)
        spec *= np.exp(1j * np.deg2rad(rng.uniform(-5, 5, (x.shape[0], 1))))
        return np.fft.irfft(spec, n=x.shape[1], axis=1)
    return x


def babble(rng: np.random.Generator, pos: FloatArray, quat: FloatArray, mics: FloatArray) -> FloatArray:
    """Six talkers at random places >= 1 m from the array, as the array hears them (n_mics, n)."""
    size = np.asarray(ROOM_M)
    talkers = []
    while len(talkers) < 6:
        p = rng.uniform(0.3, size - 0.3)
        if np.linalg.norm(p - pos) >= 1.0:
            talkers.append(SimSource(tuple(p), make_signal("speech", FS_HZ, 1.0, rng), rng.uniform(0.0, 0.2)))
    return simulate_array(Room(ROOM_M, RT60_S), mics, pos, quat, talkers, 1.0, FS_HZ, snr_db=None)


def make_case(rng: np.random.Generator, cond: str, kind: str) -> tuple[FloatArray, list[float], NDArray[np.bool_]]:
    """A noisy 1 s block (4, 16000) scaled to 0.5 peak, the true azimuths and the active-sample mask."""
    pos, yaw, srcs = place(rng, cond)
    nominal = get_array("kinect").positions_m
    mics = nominal + (rng.uniform(-0.002, 0.002, nominal.shape) if cond == "position" else 0.0)
    quat = Rotation.from_euler("z", yaw).as_quat()
    sig = [make_signal(kind, FS_HZ, 0.5 if kind == "noise" else 0.9, rng) for _ in srcs]
    sources = [SimSource(tuple(p), s, ONSET_S) for (p, _), s in zip(srcs, sig, strict=True)]
    x = simulate_array(Room(ROOM_M, RT60_S), mics, pos, quat, sources, 1.0, FS_HZ, snr_db=None)
    active = np.zeros(x.shape[1], dtype=bool)
    start = int(ONSET_S * FS_HZ)
    active[start : start + max(s.size for s in sig)] = True
    x = mismatch(x, cond, rng)
    if cond.startswith("babble"):
        b = babble(rng, pos, quat, mics)
        gain = np.sqrt(np.mean(x[:, active] ** 2) / np.mean(b[:, active] ** 2) / 10 ** (int(cond[7:]) / 10))
        x = x + gain * b
    x = add_sensor_noise(x, SNR_DB, active, rng)
    return x * (0.5 / np.max(np.abs(x))), [a for _, a in srcs], active


def pair_error_deg(est: list[float], truth: list[float]) -> tuple[float, bool]:
    """Mean error of the best pairing of estimates to truths (90 per missing one), and whether all within 10."""
    est = est + [float("nan")] * max(0, len(truth) - len(est))
    best = min((list(p) for p in itertools.permutations(est, len(truth))),
               key=lambda p: sum(azimuth_error_deg(e, t) for e, t in zip(p, truth, strict=True)))
    errs = [azimuth_error_deg(e, t) for e, t in zip(best, truth, strict=True)]
    return float(np.mean(errs)), max(errs) <= 10.0


def run(trials: int, seed: int, conditions: list[str], kinds: list[str],
        save: Callable[[list[dict[str, object]]], None]) -> list[dict[str, object]]:
    """Every condition in turn; ``save`` is called with the rows so far after each (a long run keeps them)."""
    rows: list[dict[str, object]] = []
    for cond in conditions:
        n_src = 2 if cond == "two_sources" else 1
        config = DoaConfig(max_sources=n_src)
        proc = DoaProcessor(get_array("kinect"), config)
        methods = {"doanet": lambda b, a, p=proc: [d.azimuth_rad for d in p.analyze(b).detections],
                   **anchors(config.band_hz, config.hop, n_src)}
        agent = DoaProcessor(get_array("kinect"), DoaConfig(max_sources=2))  # the agent's default
        for kind in kinds:
            rng = np.random.default_rng([seed, CONDITIONS.index(cond), kinds.index(kind)])
            errs: dict[str, list[float]] = {m: [] for m in methods}
            both: dict[str, list[bool]] = {m: [] for m in methods}
            second: list[bool] = []
            for _ in range(trials):
                block, truth, active = make_case(rng, cond, kind)
                if n_src == 1:
                    second.append(len(agent.analyze(block).detections) > 1)
                for name, est in methods.items():
                    e, ok = pair_error_deg(est(block, active)[:n_src], truth)
                    errs[name].append(e)
                    both[name].append(ok)
            row = {"condition": cond, "signal": kind,
                   "methods": {m: {**summarise(errs[m]), "all_within_10deg": float(np.mean(both[m]))} for m in methods}}
            if second:
                row["doanet_second_doa_rate"] = float(np.mean(second))
            rows.append(row)
            save(rows)
            print(f"{cond:12s} {kind:6s} " + "  ".join(f"{m}={v['mean_deg']:5.2f}"  # type: ignore[index]
                                                       for m, v in row["methods"].items()), flush=True)
    return rows


def targets(rows: list[dict]) -> dict[str, object]:
    """Never worse than the better same-band anchor in any new condition."""
    ratio = {f"{r['condition']} {r['signal']}": r["methods"]["doanet"]["mean_deg"]
             / max(min(r["methods"][a]["mean_deg"] for a in SAME_BAND_ANCHORS), 1e-9) for r in rows}
    return {"ratio_to_best_same_band_anchor": ratio, "never_worse": max(ratio.values()) <= 1.0,
            "worse_conditions": [k for k, v in ratio.items() if v > 1.0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED + 1)
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    parser.add_argument("--signals", nargs="+", default=["noise", "speech"])
    parser.add_argument("--out-dir", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args()
    args.out_dir.mkdir(parents=True, exist_ok=True)

    def save(rows: list[dict[str, object]]) -> None:
        result = {"setup": {"trials": args.trials, "trials_per_cell": args.trials, "seed": args.seed,
                            "tuning_seeds": [4, 5], "rt60_s": RT60_S, "snr_db": SNR_DB,
                            "room_m": ROOM_M, "array": "kinect", "conditions_run": args.conditions,
                            "complete": len(rows) == len(args.conditions) * len(args.signals)},
                  "conditions": rows, "targets": targets(rows)}
        (args.out_dir / "doa_conditions.json").write_text(json.dumps(stamp(result), indent=1) + "\n")

    rows = run(args.trials, args.seed, args.conditions, args.signals, save)
    print(json.dumps(targets(rows), indent=1))


if __name__ == "__main__":
    main()
