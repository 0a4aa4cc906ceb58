"""Multi-source association benchmark: the issue's 20-sensor, 4-source target, and sim 6 (Algorithm 1 vs greedy).

    python -m benchmarks.localization_multi [--scenes 200] [--sim6-trials 60] [--seed 2015]

Scenes (Table 5.1 reading of benchmarks/localization_common.py): 2-D, 10 m room, sensors and sources uniform,
Gaussian bearing noise sigma = 5 deg, bearings of each sensor shuffled (unlabelled).

"Correctly associated", per true bearing (spurious ones are not counted): found sources are matched one-to-one
to the true ones by least total distance (Hungarian); a true bearing of source s at sensor i is correct iff the
estimate matched to s uses exactly that detection of sensor i. A true bearing is a detection
that was made (missed detections are not bearings). A bearing that is used by no source, by the wrong source,
or belongs to a source that was not found counts as wrong. The denominator is every true bearing.
Reported as
* plain: over all true bearings;
* resolvable / unresolvable: split by the separation of source s's *true* bearing from sensor i to the nearest
  other source's true bearing from sensor i, more / less than 2 sigma (then even an associator that knows the
  true positions swaps the two noisy bearings in ~8% or more of cases: the bearings alone cannot tell);
* by separation bin, beside an oracle that knows the true source positions and assigns each sensor's
  detections by the same rule (one-to-one, squared normalised residual, missed-detection cost at the same
  3-sigma gate): the best any associator can do, since it has strictly more information.

Speed: wall and CPU time of ``locate_sources`` per clean scene (median over all scenes), each scene followed by
a single ``localize(method="ml")`` call on a fixed clean 20-sensor problem as the in-run reference; the shared
2-core machine's load varies, the ratio much less.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from benchmarks.localization_common import ROOM_M, save, stats
from doanet.common.geometry import wrap_angle
from doanet.common.localization import localize, locate_sources

SIGMA = float(np.deg2rad(5.0))
GATE = 3.0
RESOLVABLE_SIGMA = 2.0
BINS = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 10.0, np.inf)
Scene = tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray] | None, list[np.ndarray]]


def scene(rng: np.random.Generator, n: int, s: int, dims: int = 2, miss: float = 0.0, spurious: float = 0.0) -> Scene:
    """Sensors (N, d), sources (S, d), per-sensor shuffled azimuths (and elevations) and their labels (-1 spurious)."""
    sensors, sources = rng.uniform(0.0, ROOM_M, (n, dims)), rng.uniform(0.0, ROOM_M, (s, dims))
    az, el, lab = [], ([] if dims == 3 else None), []
    for p in sensors:
        d = sources - p
        a = np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, SIGMA, s)
        e = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])) + rng.normal(0.0, SIGMA, s) if dims == 3 else a
        keep = rng.uniform(size=s) >= miss
        extra = rng.binomial(s, spurious)
        order = rng.permutation(int(keep.sum()) + extra)
        az.append(np.concatenate([a[keep], rng.uniform(-np.pi, np.pi, extra)])[order])
        lab.append(np.concatenate([np.arange(s)[keep], -np.ones(extra, dtype=int)])[order])
        if el is not None:
            el.append(np.concatenate([e[keep], rng.uniform(-0.5, 0.5, extra)])[order])
    return sensors, sources, az, el, lab


def separation_sigma(sensors: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """(N, S): angle from source s's true bearing at sensor i to the nearest other source's, in sigmas."""
    d = sources[None] - sensors[:, None]
    th = np.arctan2(d[..., 1], d[..., 0])
    diff = np.abs(wrap_angle(th[:, :, None] - th[:, None, :]))
    diff[:, np.arange(len(sources)), np.arange(len(sources))] = np.inf
    return np.asarray(diff.min(axis=2) / SIGMA)


def _truth_slots(labels: list[np.ndarray], s: int) -> np.ndarray:
    """(N, S) detection index of source s's bearing at sensor i, -1 where missed."""
    out = np.full((len(labels), s), -1)
    for i, lab in enumerate(labels):
        for j, k in enumerate(lab):
            if k >= 0:
                out[i, k] = j
    return out


def correct_greedy(found: np.ndarray, assignment: np.ndarray, sources: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """(N, S) bool: the true bearing exists and is used by the estimate matched to its source."""
    ok = np.zeros(slots.shape, dtype=bool)
    if len(found) == 0:
        return ok
    rows, cols = linear_sum_assignment(np.nan_to_num(np.linalg.norm(found[:, None] - sources[None], axis=-1), nan=1e9))
    for r, c in zip(rows, cols, strict=True):
        ok[:, c] = (slots[:, c] >= 0) & (assignment[r] == slots[:, c])
    return ok


def correct_oracle(sensors: np.ndarray, sources: np.ndarray, az: list[np.ndarray], slots: np.ndarray) -> np.ndarray:
    """(N, S) bool for the oracle that knows the true positions (same gate and missed-detection cost)."""
    s = len(sources)
    ok = np.zeros(slots.shape, dtype=bool)
    for i, (p, a) in enumerate(zip(sensors, az, strict=True)):
        pred = np.arctan2(sources[:, 1] - p[1], sources[:, 0] - p[0])
        z2 = (wrap_angle(a[None, :] - pred[:, None]) / SIGMA) ** 2
        cost = np.hstack([np.minimum(z2, GATE**2), np.where(np.eye(s, dtype=bool), GATE**2, np.inf)])
        src, det = linear_sum_assignment(cost)
        inside = (det < len(a)) & (cost[src, det] < GATE**2)
        ok[i, src[inside]] = slots[i, src[inside]] == det[inside]
    return ok


def _reference() -> tuple[np.ndarray, np.ndarray]:
    """A fixed clean 20-sensor single-source problem for the in-run timing reference."""
    rng = np.random.default_rng(0)
    sensors, source = rng.uniform(0.0, ROOM_M, (20, 2)), rng.uniform(0.0, ROOM_M, 2)
    d = source - sensors
    return sensors, np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, SIGMA, 20)


def _shares(ok: np.ndarray, sep: np.ndarray, exists: np.ndarray) -> dict[str, float]:
    """Shares over the true bearings that were detected (``exists``); missed detections are not bearings."""
    ok, sep = ok[exists], sep[exists]
    res = sep > RESOLVABLE_SIGMA
    return {"plain": float(ok.mean()), "resolvable": float(ok[res].mean()), "unresolvable": float(ok[~res].mean()),
            "resolvable_fraction": float(res.mean()), "bearings": int(len(ok))}


def target(rng: np.random.Generator, scenes: int, miss: float, spurious: float) -> dict[str, Any]:
    """The issue's target scene, 20 sensors x 4 sources; association shares, errors, sources missed, timing."""
    ref_s, ref_az = _reference()
    g, o, sep, ex, errs, wall, cpu, ref = [], [], [], [], [], [], [], []
    missing = extra = 0
    for _ in range(scenes):
        sensors, sources, az, _, lab = scene(rng, 20, 4, 2, miss, spurious)
        t, c = time.perf_counter(), time.process_time()
        out = locate_sources(sensors, az, SIGMA, gate_sigma=GATE)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        t = time.perf_counter()
        localize(ref_s, ref_az, SIGMA, method="ml")
        ref.append(time.perf_counter() - t)
        found = np.stack([e.position_m for e in out.estimates]) if len(out) else np.zeros((0, 2))
        slots = _truth_slots(lab, 4)
        g.append(correct_greedy(found, np.asarray(out.assignment), sources, slots))
        o.append(correct_oracle(sensors, sources, az, slots))
        sep.append(separation_sigma(sensors, sources))
        ex.append(slots >= 0)
        if len(found):
            rows, cols = linear_sum_assignment(np.nan_to_num(np.linalg.norm(found[:, None] - sources[None], axis=-1),
                                                             nan=1e9))
            errs += [float(np.linalg.norm(found[r] - sources[c])) for r, c in zip(rows, cols, strict=True)]
            missing, extra = missing + 4 - len(rows), extra + len(found) - len(rows)
        else:
            missing += 4
    gg, oo, ss, ee = (np.concatenate(x).ravel() for x in (g, o, sep, ex))
    inbin = [ee & (ss >= lo) & (ss < hi) for lo, hi in itertools.pairwise(BINS)]
    bins = [{"sep_sigma": [lo, hi], "n": int(b.sum()), "greedy": float(gg[b].mean()), "oracle": float(oo[b].mean())}
            for (lo, hi), b in zip(itertools.pairwise(BINS), inbin, strict=True)]
    return {"scenes": scenes, "greedy": _shares(gg, ss, ee), "oracle": _shares(oo, ss, ee), "by_separation": bins,
            "error_m": stats(errs), "sources_missed": missing, "extra_sources": extra,
            "ms_wall_median": float(np.median(wall)) * 1e3, "ms_cpu_median": float(np.median(cpu)) * 1e3,
            "ms_wall_mean": float(np.mean(wall)) * 1e3, "ref_ml_ms_median": float(np.median(ref)) * 1e3,
            "ratio_to_ref_ml": float(np.median(wall) / np.median(ref))}


def sim6(rng: np.random.Generator, trials: int) -> dict[str, Any]:
    """Thesis sim 6 (3-D, known source count): Algorithm 1 and greedy on the same scenes."""
    res: dict[str, Any] = {}
    for s, n in ((1, 3), (1, 5), (1, 8), (2, 3), (2, 5), (2, 8), (3, 3), (3, 5)):  # S3_N8: 3^8 ML solves, ~3 s
        errs: dict[str, list[float]] = {"exhaustive": [], "greedy": []}
        ms: dict[str, float] = {"exhaustive": 0.0, "greedy": 0.0}
        for _ in range(trials):
            sensors, sources, az, el, _ = scene(rng, n, s, 3)
            for method in errs:
                t = time.perf_counter()
                out = locate_sources(sensors, az, SIGMA, elevation_rad=el, method=method,  # type: ignore[arg-type]
                                     n_sources=s)
                ms[method] += (time.perf_counter() - t) * 1e3 / trials
                found = np.stack([e.position_m for e in out.estimates]) if len(out) else np.zeros((0, 3))
                d = np.nan_to_num(np.linalg.norm(found[:, None] - sources[None], axis=-1), nan=1e9)
                rows, cols = linear_sum_assignment(d)
                errs[method] += [float(d[r, c]) if d[r, c] < 1e9 else float("nan")
                                 for r, c in zip(rows, cols, strict=True)]
                errs[method] += [float("nan")] * (s - len(rows))
        res[f"S{s}_N{n}"] = {m: {**stats(e), "ms_per_scene": ms[m]} for m, e in errs.items()}
    return res


def plot(results: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for key, style in (("clean", "-"), ("missed20_spurious10", "--")):
        bins = results[key]["by_separation"]
        x = np.arange(len(bins))
        for who, colour in (("greedy", "C0"), ("oracle", "k")):
            axes[0].plot(x, [b[who] for b in bins], style, color=colour, marker="o", ms=3, label=f"{who}, {key}")
        axes[0].set_xticks(x, [f"{b['sep_sigma'][0]:g}-{b['sep_sigma'][1]:g}" for b in bins], fontsize=7)
    axes[0].set_xlabel("separation from nearest other source's true bearing [sigma]")
    axes[0].set_ylabel("bearings correctly associated")
    axes[0].set_title("20 sensors, 4 sources, 5 deg (oracle: true positions known)")
    axes[0].legend(fontsize=7)
    axes[0].grid(alpha=0.3)
    keys = list(results["sim6"])
    x = np.arange(len(keys))
    for k, (method, colour) in enumerate((("exhaustive", "C1"), ("greedy", "C0"))):
        axes[1].bar(x + 0.4 * k - 0.2, [results["sim6"][c][method]["mean"] for c in keys], 0.4, color=colour,
                    label="Algorithm 1" if method == "exhaustive" else "greedy")
    axes[1].set_xticks(x, keys, fontsize=7)
    axes[1].set_ylabel("mean distance error [m]")
    axes[1].set_title("sim 6 (3-D, known count), same scenes")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def targets(results: dict[str, Any]) -> list[str]:
    """The issue's multi-source targets, each as a PASS/FAIL line (plain share reported beside the oracle)."""
    clean, noisy = results["clean"], results["missed20_spurious10"]
    g, o = clean["greedy"], clean["oracle"]
    ratio = noisy["error_m"]["median"] / clean["error_m"]["median"]
    s1 = results["sim6"]["S1_N5"]
    return [
        f"{'PASS' if clean['ms_wall_median'] < 10 else 'FAIL'} 20x4 median {clean['ms_wall_median']:.2f} ms wall "
        f"({clean['ms_cpu_median']:.2f} ms CPU) per scene < 10 ms; {clean['ratio_to_ref_ml']:.2f}x one "
        f"localize(ml) call ({clean['ref_ml_ms_median']:.3f} ms) in the same run",
        f"{'PASS' if g['resolvable'] >= 0.95 else 'FAIL'} resolvable (> {RESOLVABLE_SIGMA:g} sigma, "
        f"{g['resolvable_fraction']:.1%} of bearings) correctly associated {g['resolvable']:.2%} >= 95% "
        f"(oracle {o['resolvable']:.2%})",
        f"{'PASS' if g['plain'] >= 0.95 else 'FAIL'} plain correctly associated {g['plain']:.2%} >= 95% "
        f"(oracle knowing the true positions: {o['plain']:.2%}; unresolvable {g['unresolvable']:.2%} vs "
        f"{o['unresolvable']:.2%})",
        f"{'PASS' if noisy['sources_missed'] == 0 and ratio <= 2 else 'FAIL'} 20% missed / 10% spurious: "
        f"{noisy['sources_missed']} of {4 * noisy['scenes']} sources missed, {noisy['extra_sources']} extra, "
        f"median error {ratio:.2f}x clean (<= 2x)",
        f"{'PASS' if s1['greedy']['mean'] <= 1.05 * s1['exhaustive']['mean'] else 'FAIL'} sim6 S1_N5 greedy "
        f"{s1['greedy']['mean']:.3f} m vs Algorithm 1 {s1['exhaustive']['mean']:.3f} m (within 5%)",
    ]


def main(scenes: int, sim6_trials: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    results: dict[str, Any] = {"seed": seed, "sigma_deg": 5.0, "gate_sigma": GATE, "load_average": os.getloadavg(),
                               "definition": __doc__.split("\n\n")[2:4]}
    results["clean"] = target(rng, scenes, 0.0, 0.0)
    results["missed20_spurious10"] = target(rng, scenes, 0.2, 0.1)
    results["sim6"] = sim6(rng, sim6_trials)
    for key in ("clean", "missed20_spurious10"):
        r = results[key]
        print(f"{key}: greedy {r['greedy']}\n  oracle {r['oracle']}\n  error {r['error_m']}, missed "
              f"{r['sources_missed']}, extra {r['extra_sources']}, {r['ms_wall_median']:.2f} ms wall, "
              f"{r['ms_cpu_median']:.2f} ms CPU, ref ml {r['ref_ml_ms_median']:.3f} ms")
        for b in r["by_separation"]:
            print(f"    sep {b['sep_sigma']}: n {b['n']}, greedy {b['greedy']:.4f}, oracle {b['oracle']:.4f}")
    for k, v in results["sim6"].items():
        print(f"  sim6 {k}: " + ", ".join(f"{m} mean {s['mean']:.3f} failed {s['failed']} {s['ms_per_scene']:.1f} ms"
                                          for m, s in v.items()))
    results["targets"] = targets(results)
    results["seconds"] = time.perf_counter() - t0
    print("\n" + "\n".join(results["targets"]))
    path = save("localization_multi", results)
    plot(results, str(path.with_suffix(".png")))
    print(f"saved {path} and {path.with_suffix('.png')}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", type=int, default=200)
    parser.add_argument("--sim6-trials", type=int, default=60)
    parser.add_argument("--seed", type=int, default=2015)
    args = parser.parse_args()
    main(args.scenes, args.sim6_trials, args.seed)
