"""Solver speed per estimator, single estimates and batched, all ratios taken in one run.

Prints a table and saves ``results/localization_speed.json`` and ``.png``. Each estimator runs on the same
seeded 10 m-room scenes (5 degree noise); its mean distance error on them is reported beside its time so
"faster at equal accuracy" can be read off directly.

    python -m benchmarks.localization_speed [--scenes 40]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from benchmarks.localization_common import save, scene
from doanet.common.localization import localize, localize_batch, locate_sources

SIGMA = np.deg2rad(5.0)
SINGLE = {
    "ml": {}, "wls": {}, "centroid": {}, "rwls": {"max_subset_size": 5}, "grid": {},
    "gp-fast": {"precision_m": 1e-4}, "gp": {"precision_m": 0.05},
}


def time_single(method: str, opts: dict[str, Any], scenes: list, repeat: int) -> tuple[float, float]:  # type: ignore[type-arg]
    """(seconds per estimate, mean distance error) over the scenes; best of ``repeat`` passes."""
    best = np.inf
    errs = []
    for k in range(repeat):
        t0 = time.perf_counter()
        for sc in scenes:
            est = localize(sc.sensors_m, sc.azimuth_rad, SIGMA, elevation_rad=sc.elevation_rad, method=method,  # type: ignore[arg-type]
                           **opts)
            if k == 0:
                errs.append(np.linalg.norm(est.position_m - sc.source_m))
        best = min(best, (time.perf_counter() - t0) / len(scenes))
    return float(best), float(np.mean(errs))


def time_batch(method: str, n: int, batch: int, dims: int, rng: np.random.Generator) -> float:
    scs = [scene(rng, n, SIGMA, dims=dims) for _ in range(batch)]
    pos = np.stack([s.sensors_m for s in scs])
    az = np.stack([s.azimuth_rad for s in scs])
    el = None if dims == 2 else np.stack([s.elevation_rad for s in scs])  # type: ignore[misc]
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        localize_batch(pos, az, SIGMA, elevation_rad=el, method=method)  # type: ignore[arg-type]
        best = min(best, (time.perf_counter() - t0) / batch)
    return float(best)


def interleaved_ratio(scenes: list, slow: str, fast: str) -> tuple[float, float]:  # type: ignore[type-arg]
    """Time of ``slow`` over ``fast`` on the same scenes, the two called one after the other on each scene, so
    both see the same moments of a shared machine (their separate timings above are minutes apart): as
    (wall-clock ratio, CPU-time ratio). The thread's CPU time leaves out the moments other processes ran."""
    wall = {slow: 0.0, fast: 0.0}
    cpu = {slow: 0.0, fast: 0.0}
    for sc in scenes:
        for method in (slow, fast):
            t0, c0 = time.perf_counter(), time.thread_time()
            localize(sc.sensors_m, sc.azimuth_rad, SIGMA, elevation_rad=sc.elevation_rad, method=method,  # type: ignore[arg-type]
                     **SINGLE[method])
            wall[method] += time.perf_counter() - t0
            cpu[method] += time.thread_time() - c0
    return wall[slow] / wall[fast], cpu[slow] / cpu[fast]


def time_multi(rng: np.random.Generator, scenes: int) -> float:
    times = []
    for _ in range(scenes):
        sensors = rng.uniform(0.0, 10.0, (20, 2))
        sources = rng.uniform(0.0, 10.0, (4, 2))
        az = [np.arctan2(sources[:, 1] - p[1], sources[:, 0] - p[0]) + rng.normal(0.0, SIGMA, 4) for p in sensors]
        t0 = time.perf_counter()
        locate_sources(sensors, [rng.permutation(a) for a in az], SIGMA)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(n_scenes: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    res: dict[str, Any] = {"single_2d": {}, "single_3d": {}, "batched": {}}
    res["ratios"] = {}
    for n in (5, 10, 20):
        scs = [scene(rng, n, SIGMA) for _ in range(n_scenes)]
        for method, opts in SINGLE.items():
            few = scs[: max(5, n_scenes // 8)] if method in ("gp", "rwls") else scs
            t, e = time_single(method, opts, few, 1 if method in ("gp", "rwls", "gp-fast") else 3)
            res["single_2d"].setdefault(method, {})[str(n)] = {"us": t * 1e6, "mean_error_m": e}
        wall, cpu = interleaved_ratio(scs, "gp-fast", "ml")
        res["ratios"][f"gp-fast_1e-4_over_ml_N{n}"] = wall
        res.setdefault("ratios_cpu", {})[f"gp-fast_1e-4_over_ml_N{n}"] = cpu
    for n in (5, 10):
        scs = [scene(rng, n, SIGMA, dims=3) for _ in range(max(5, n_scenes // 4))]
        for method, opts in {"ml": {}, "wls": {}, "gp-fast": {"precision_m": 1e-3}}.items():
            t, e = time_single(method, opts, scs, 1 if method == "gp-fast" else 3)
            res["single_3d"].setdefault(method, {})[str(n)] = {"us": t * 1e6, "mean_error_m": e}
    for method in ("ml", "wls"):
        for dims in (2, 3):
            res["batched"][f"{method}_{dims}d_N20"] = {"us": time_batch(method, 20, 2000, dims, rng) * 1e6}
    res["multi_20x4_ms_median"] = time_multi(rng, 30) * 1e3
    report(res)
    path = save("localization_speed", res)
    plot(res, str(path.with_suffix(".png")))
    print(f"saved {path} and {path.with_suffix('.png')}")


def report(res: dict[str, Any]) -> None:
    print("single 2-D estimate, microseconds (mean distance error m) by number of sensors")
    for method, row in res["single_2d"].items():
        print(f"  {method:>9} " + "  ".join(f"N={n}: {v['us']:9.0f} ({v['mean_error_m']:.3f})" for n, v in row.items()))
    print("single 3-D estimate")
    for method, row in res["single_3d"].items():
        print(f"  {method:>9} " + "  ".join(f"N={n}: {v['us']:9.0f} ({v['mean_error_m']:.3f})" for n, v in row.items()))
    print("batched (2000 problems), microseconds per estimate")
    for k, v in res["batched"].items():
        print(f"  {k:>12}: {v['us']:.1f}")
    print(f"multi-source 20 sensors x 4 sources (greedy): {res['multi_20x4_ms_median']:.1f} ms per scene (median)")
    for k, v in res["ratios"].items():
        print(f"  {k} (interleaved): {v:.1f}x {'PASS' if v >= 10 else 'FAIL'} (target >= 10x; "
              f"CPU time {res['ratios_cpu'][k]:.1f}x)")
    b = res["batched"]["ml_2d_N20"]["us"]
    print(f"  batched ML 2-D N=20: {b:.1f} us {'PASS' if b < 50 else 'FAIL'} (target < 50 us)")


def plot(res: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for method, row in res["single_2d"].items():
        ax.plot([int(n) for n in row], [v["us"] for v in row.values()], marker="o", label=method)
    ax.axhline(res["batched"]["ml_2d_N20"]["us"], color="k", ls=":", label="ml batched (N=20)")
    ax.set_yscale("log")
    ax.set_xlabel("sensors N_S")
    ax.set_ylabel("time per estimate [us]")
    ax.set_title("localization speed (2-D, single estimates)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    main(args.scenes, args.seed)
