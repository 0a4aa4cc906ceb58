"""Does ML-DOA return the likelihood's maximum? Simulation 3 at high bearing noise against an exhaustive search.

    python -m benchmarks.localization_exact_ml [--degrees 45,50] [--grid-m 0.04] [--old-tree PATH]

The scenes are exactly those of ``localization_accuracy``'s simulation 3 (seed 2015, 300 trials: its random
stream is replayed through simulations 1 and 2 without running their estimators). For each trial the "exact"
ML answer is the lowest chi^2 (a sensor position counting its own residual as zero, :func:`fit_cost`) in
GP-DOA's box (side 10 m around WLS-DOA, the box ML is confined to) over: a ``grid_m`` grid whose best
cells, at least 0.3 m apart, are polished by Levenberg–Marquardt; the sensor positions; and the answers of
the codes compared, each only where it lies inside the box. A code "reaches the maximum" in a trial when its
chi^2 is within 1e-4 of that; ``outside_box`` counts its answers outside the box.

``--old-tree`` also runs an older checkout's ``common.localization.localize`` (the layout before the
``doanet`` package, e.g. ``git worktree add /tmp/old 831d333``) on the same scenes, in a subprocess.
Saves ``results/localization_exact_ml.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.localization_common import FloatArray, Scene, save, scene
from doanet.common.localization import localize
from doanet.common.localization.boundary import fit_cost
from doanet.common.localization.inputs import observations
from doanet.common.localization.ml import levenberg_marquardt, robust_start
from doanet.common.localization.model import Problem, chi2

SIGMA5 = np.deg2rad(5.0)
HALF_BOX_M = 5.0  # localize's default range_m = 10 m


def sim3_scenes(trials: int = 300, seed: int = 2015) -> dict[int, list[Scene]]:
    """Simulation 3's scenes per bearing sigma [deg], drawn as ``localization_accuracy.main`` draws them."""
    rng = np.random.default_rng(seed)
    for n in [3, 4, 5, 6, 8, 10, 12, 15, 20]:  # sim1: max(50, trials // 3) per N
        for _ in range(max(50, trials // 3)):
            scene(rng, n, SIGMA5)
    for n in [3, 5, 8, 10, 15, 20]:  # sim2: trials per N
        for _ in range(trials):
            scene(rng, n, SIGMA5)
    return {deg: [scene(rng, 10, np.deg2rad(deg)) for _ in range(trials // 2)] for deg in range(5, 55, 5)}


def exhaustive(sc: Scene, sigma: float, grid_m: float, extra: list[FloatArray]) -> tuple[FloatArray, float]:
    """Lowest-chi^2 position (d,) in the box and its chi^2: grid, polished best cells, sensors, ``extra``."""
    p = observations(sc.sensors_m, sc.azimuth_rad, sigma).problem()
    lo = robust_start(p)[1] - HALF_BOX_M
    g = np.arange(0.5 * grid_m, 2 * HALF_BOX_M, grid_m)
    pts = np.stack([a.ravel() for a in np.meshgrid(lo[0, 0] + g, lo[0, 1] + g)], axis=1)
    cost = chi2(p.select(np.zeros(len(pts), dtype=np.intp)), pts)
    starts: list[FloatArray] = []
    for q in pts[np.argsort(cost)[:400]]:
        if all(np.hypot(*(q - s)) > 0.3 for s in starts):
            starts.append(q)
        if len(starts) == 8:
            break
    st = np.array(starts)
    box = (np.repeat(lo, len(st), axis=0), np.repeat(lo + 2 * HALF_BOX_M, len(st), axis=0))
    pol, _ = levenberg_marquardt(p.select(np.zeros(len(st), dtype=np.intp)), st, max_iter=300, box_m=box)
    cand = np.concatenate([pol, sc.sensors_m, np.array(extra).reshape(-1, 2)])
    cand = cand[np.all((cand >= lo - 1e-9) & (cand <= lo + 2 * HALF_BOX_M + 1e-9), axis=1)]
    f = fit_cost(p.select(np.zeros(len(cand), dtype=np.intp)), cand)
    b = int(np.argmin(f))
    return cand[b], float(f[b])


_OLD = """
import sys, numpy as np
sys.path.insert(0, sys.argv[1])
from common.localization import localize
d = np.load(sys.argv[2])
out = [localize(s, a, float(d["sigma"]), method="ml").position_m for s, a in zip(d["sensors"], d["az"])]
np.save(sys.argv[3], np.array(out))
"""


def run_old(tree: str, scs: list[Scene], sigma: float) -> FloatArray:
    """Positions (T, 2) from an older checkout's ``common.localization.localize``, run in a subprocess."""
    with tempfile.TemporaryDirectory() as tmp:
        inp, out = Path(tmp) / "in.npz", Path(tmp) / "out.npy"
        np.savez(inp, sensors=np.stack([s.sensors_m for s in scs]), az=np.stack([s.azimuth_rad for s in scs]),
                 sigma=sigma)
        subprocess.run([sys.executable, "-c", _OLD, tree, str(inp), str(out)], check=True, cwd=tmp)
        return np.asarray(np.load(out), dtype=np.float64)


def level(scs: list[Scene], deg: int, grid_m: float, old_tree: str | None) -> dict[str, Any]:
    """Mean error and 'reaches the maximum' count of each code against the exhaustive answer, one sigma."""
    sigma = float(np.deg2rad(deg))
    codes: dict[str, FloatArray] = {"ml": np.array([localize(s.sensors_m, s.azimuth_rad, sigma).position_m
                                                    for s in scs])}
    if old_tree:
        codes["ml_old"] = run_old(old_tree, scs, sigma)
    truth = np.stack([s.source_m for s in scs])
    lo = np.concatenate([robust_start(observations(s.sensors_m, s.azimuth_rad, sigma).problem())[1] for s in scs])
    lo -= HALF_BOX_M
    best, best_cost = [], []
    for i, sc in enumerate(scs):
        pos, c = exhaustive(sc, sigma, grid_m, [v[i] for v in codes.values() if np.isfinite(v[i]).all()])
        best.append(pos)
        best_cost.append(c)
    row: dict[str, Any] = {"trials": len(scs),
                           "exact_ml_mean_error_m": float(np.linalg.norm(np.array(best) - truth, axis=1).mean())}
    for name, pos in codes.items():
        az = np.stack([s.azimuth_rad for s in scs])
        p = Problem(np.stack([s.sensors_m for s in scs]), az, np.full_like(az, sigma))
        cost = fit_cost(p, pos)
        row[name] = {"mean_error_m": float(np.nanmean(np.linalg.norm(pos - truth, axis=1))),
                     "reaches_max": int(np.sum(cost <= np.array(best_cost) + 1e-4)),
                     "mean_chi2_excess": float(np.nanmean(cost - np.array(best_cost))),
                     "outside_box": int(np.sum(np.any((pos < lo - 1e-6) | (pos > lo + 2 * HALF_BOX_M + 1e-6), axis=1)))}
    if old_tree:
        cn, co = (fit_cost(p, codes[k]) for k in ("ml", "ml_old"))
        row["new_below_old"], row["old_below_new"] = int(np.sum(cn < co - 1e-4)), int(np.sum(co < cn - 1e-4))
    return row


def main(degrees: list[int], grid_m: float, old_tree: str | None) -> None:
    t0 = time.perf_counter()
    allscs = sim3_scenes()
    res: dict[str, Any] = {"grid_m": grid_m, "old_tree": old_tree, "levels": {}}
    for deg in degrees:
        res["levels"][str(deg)] = level(allscs[deg], deg, grid_m, old_tree)
        print(f"{deg} deg: {json.dumps(res['levels'][str(deg)])}", flush=True)
    res["seconds"] = time.perf_counter() - t0
    print(f"saved {save('localization_exact_ml', res)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--degrees", default="45,50")
    parser.add_argument("--grid-m", type=float, default=0.04)
    parser.add_argument("--old-tree", default=None)
    args = parser.parse_args()
    main([int(d) for d in args.degrees.split(",")], args.grid_m, args.old_tree)
