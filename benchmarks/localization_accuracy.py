"""Reproduce the thesis simulations 1-5 (Table 5.1) with every estimator beside the Cramér–Rao reference.

Prints tables and saves ``results/localization_accuracy.json`` and ``.png``. See
:mod:`benchmarks.localization_common` for how Table 5.1 is read. Trial counts are far below the thesis'
10^5 so the whole run stays within minutes on a laptop core; ``--trials`` scales them.

    python -m benchmarks.localization_accuracy [--trials 300] [--sims sim1,sim2,sim3,sim4,sim5,crb]

Simulation 6 (3-D, several sources: Algorithm 1 against the scalable associator) and the issue's
multi-source targets are in :mod:`benchmarks.localization_multi`.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.localization_common import Scene, crb_reference, crb_stats, save, scene, stats
from doanet.common.localization import localize

SIGMA5 = np.deg2rad(5.0)
Runner = Callable[[Scene, float, float], np.ndarray]


def _est(method: str, **kw: Any) -> Runner:
    def run(sc: Scene, sigma: float, pos_sigma: float) -> np.ndarray:
        ps = pos_sigma if (pos_sigma > 0 and kw.get("pose_aware", True)) else None
        opts = {k: v for k, v in kw.items() if k != "pose_aware"}
        if method == "rwls" and len(sc.sensors_m) > 12:
            opts["max_subset_size"] = 5  # all 2^N subsets is seconds per estimate beyond 12 sensors
        return localize(sc.sensors_m, sc.azimuth_rad, sigma, elevation_rad=sc.elevation_rad, method=method,  # type: ignore[arg-type]
                        position_sigma_m=ps, **opts).position_m
    return run


def sweep(rng: np.random.Generator, runners: dict[str, Runner], ns: list[int], trials: int, *, sigma: float,
          dims: int = 2, pos_sigma: float = 0.0) -> dict[str, Any]:
    """For each sensor count, distance-error statistics per estimator and the CRB reference."""
    out: dict[str, Any] = {}
    for n in ns:
        errs: dict[str, list[float]] = {k: [] for k in runners}
        refs = []
        for _ in range(trials):
            sc = scene(rng, n, sigma, dims=dims, pos_sigma_m=pos_sigma)
            refs.append(crb_reference(sc, sigma, pos_sigma))
            for name, run in runners.items():
                errs[name].append(float(np.linalg.norm(run(sc, sigma, pos_sigma) - sc.source_m)))
        out[str(n)] = {"crb": crb_stats(refs), **{k: stats(v) for k, v in errs.items()}}
    return out


def print_table(title: str, res: dict[str, Any], key: str = "N") -> None:
    names = [k for k in next(iter(res.values())) if k != "crb"]
    print(f"\n{title}\n{key:>6} {'CRB mean':>9} {'CRB rmse':>9} " + " ".join(f"{n:>16}" for n in names))
    for x, row in res.items():
        cells = " ".join(f"{row[n]['mean']:7.3f}/{row[n]['rmse']:7.3f} " for n in names)
        print(f"{x:>6} {row['crb']['mean']:9.3f} {row['crb']['rmse']:9.3f} {cells}")
    print("        (cells: mean / RMSE distance error, metres)")


def sim1(rng: np.random.Generator, trials: int) -> dict[str, Any]:
    runners = {"centroid": _est("centroid"), "wls": _est("wls"), "rwls": _est("rwls"),
               "grid": _est("grid", range_m=15.0), "gp": _est("gp", range_m=15.0, precision_m=0.05),
               "ml": _est("ml")}
    return sweep(rng, runners, [3, 4, 5, 6, 8, 10, 12, 15, 20], trials, sigma=SIGMA5)


def sim2(rng: np.random.Generator, trials: int) -> dict[str, Any]:
    runners = {"wls": _est("wls"), "gp-fast-1e-2": _est("gp-fast", precision_m=1e-2),
               "gp-fast-1e-4": _est("gp-fast", precision_m=1e-4), "ml": _est("ml")}
    return sweep(rng, runners, [3, 5, 8, 10, 15, 20], trials, sigma=SIGMA5)


def sim3(rng: np.random.Generator, trials: int, n: int) -> dict[str, Any]:
    runners = {"wls": _est("wls"), "gp-fast": _est("gp-fast"), "ml": _est("ml")}
    return {str(deg): sweep(rng, runners, [n], trials, sigma=np.deg2rad(deg))[str(n)] for deg in range(5, 55, 5)}


def sim4(rng: np.random.Generator, trials: int, n: int) -> dict[str, Any]:
    runners = {"wls": _est("wls"), "gp-fast": _est("gp-fast", pose_aware=False), "ml": _est("ml")}
    return {f"{e:.1f}": sweep(rng, runners, [n], trials, sigma=SIGMA5, pos_sigma=e)[str(n)]
            for e in np.arange(0.0, 1.05, 0.1)}


def sim5(rng: np.random.Generator, trials: int) -> dict[str, Any]:
    runners = {"wls": _est("wls"), "gp-fast-1e-3": _est("gp-fast", precision_m=1e-3), "ml": _est("ml")}
    return sweep(rng, runners, [3, 5, 8, 10, 15, 20], trials, sigma=SIGMA5, dims=3)


def crb_target(rng: np.random.Generator, trials: int) -> dict[str, Any]:
    """Many trials of ML and WLS only (batched: the same ml() as localize()) for the issue's CRB targets."""
    from doanet.common.localization import localize_batch

    res: dict[str, Any] = {}
    for dims in (2, 3):
        for n in (5, 10, 20):
            scs = [scene(rng, n, SIGMA5, dims=dims) for _ in range(trials)]
            pos = np.stack([s.sensors_m for s in scs])
            az = np.stack([s.azimuth_rad for s in scs])
            el = None if dims == 2 else np.stack([s.elevation_rad for s in scs])  # type: ignore[misc]
            row: dict[str, Any] = {"crb": crb_stats([crb_reference(s, SIGMA5) for s in scs])}
            truth = np.stack([s.source_m for s in scs])
            for method in ("ml", "wls"):
                out = localize_batch(pos, az, SIGMA5, elevation_rad=el, method=method)  # type: ignore[arg-type]
                row[method] = stats(list(np.linalg.norm(out.position_m - truth, axis=1)))
            res[f"{dims}d_N{n}"] = row
    return res


def plot(results: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(k, v) for k, v in results.items() if k.startswith("sim")]
    if not panels:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4), squeeze=False)
    for ax, (name, res) in zip(axes[0], panels, strict=True):
        xs = list(res)
        x = [float(v) for v in xs]
        ax.plot(x, [res[k]["crb"]["mean"] for k in xs], "k--", lw=2, label="CRB reference")
        for est in (e for e in res[xs[0]] if e != "crb"):
            ax.plot(x, [res[k][est]["mean"] for k in xs], marker="o", ms=3, label=est)
        ax.set_title(name)
        ax.set_xlabel({"sim3": "bearing sigma [deg]", "sim4": "sensor position sigma [m]"}.get(name.split("_")[0],
                                                                                              "sensors N_S"))
        ax.set_ylabel("mean distance error [m]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def targets(results: dict[str, Any]) -> list[str]:
    """The issue's accuracy targets, each as a PASS/FAIL line."""
    lines = []
    for key, row in results.get("crb_target", {}).items():
        tol_mean, tol_rmse = (0.03, 0.05) if key.startswith("2d") else (0.05, 0.05)
        rm, rr = row["ml"]["mean"] / row["crb"]["mean"], row["ml"]["rmse"] / row["crb"]["rmse"]
        ok = abs(rm - 1) <= tol_mean and abs(rr - 1) <= tol_rmse
        lines.append(f"{'PASS' if ok else 'FAIL'} {key} ({row['ml']['n']} trials): ml mean/CRB {rm:.3f}, "
                     f"rmse/CRB-rmse {rr:.3f}; wls mean/CRB {row['wls']['mean'] / row['crb']['mean']:.3f}")
    for sim in (k for k in results if k.startswith(("sim3", "sim4"))):
        for x, row in results[sim].items():
            best = min(row["wls"]["mean"], row["gp-fast"]["mean"])
            ratio = row["ml"]["mean"] / best
            lines.append(f"{'PASS' if ratio <= 1.02 else 'FAIL'} {sim} at {x}: ml / min(wls, gp-fast) = {ratio:.3f}")
    return lines


def main(trials: int, sims: list[str], seed: int) -> None:
    rng = np.random.default_rng(seed)
    results: dict[str, Any] = {"trials": trials, "seed": seed}
    t0 = time.perf_counter()
    jobs: dict[str, Callable[[], dict[str, Any]]] = {
        "sim1": lambda: sim1(rng, max(50, trials // 3)),
        "sim2": lambda: sim2(rng, trials),
        "sim3_N10": lambda: sim3(rng, trials // 2, 10),
        "sim4_N10": lambda: sim4(rng, trials // 2, 10),
        "sim5": lambda: sim5(rng, max(50, trials // 3)),
        "crb_target": lambda: crb_target(rng, 10 * trials),
    }
    for name, job in jobs.items():
        if name.split("_")[0] not in sims and not (name == "crb_target" and "crb" in sims):
            continue
        t = time.perf_counter()
        results[name] = job()
        print(f"[{name}: {time.perf_counter() - t:.0f} s]")
        print_table(name, results[name], "x" if name.startswith(("sim3", "sim4")) else "N")
    results["targets"] = targets(results)
    results["seconds"] = time.perf_counter() - t0
    print("\n" + "\n".join(results["targets"]))
    path = save("localization_accuracy", results)
    plot(results, str(path.with_suffix(".png")))
    print(f"saved {path} and {path.with_suffix('.png')}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--sims", default="sim1,sim2,sim3,sim4,sim5,crb")
    parser.add_argument("--seed", type=int, default=2015)
    args = parser.parse_args()
    main(args.trials, args.sims.split(","), args.seed)
