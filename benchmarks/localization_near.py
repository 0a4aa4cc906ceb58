"""A source beside a sensor: how often ``localize`` refuses, and how far off it is, against the CRB reference.

    python -m benchmarks.localization_near [--trials 1000] [--seed 23]

Scenes (issue 11): the 10 m room of Table 5.1 (benchmarks/localization_common.py), N sensors uniform in it,
the source at distance ``d`` from sensor 0 in a uniformly random direction, Gaussian bearing noise sigma =
5 deg (azimuth, and elevation in 3-D), method "ml". Every trial is counted: ``refused`` is the share with
``ok=False`` (their reasons are tallied); ``mean_error_m`` is over every trial, a refusal counting with its
best-effort position, or with the room's diagonal when it has none; ``ratio`` is that mean over the mean of
the CRB reference (E|x| of N(0, CRB) at the true source, as in localization_accuracy). Targets: refused <=
0.5% and ratio <= 1.10 for d in 0.1-1 m and N in 3-10. Saves ``results/localization_near.json``.

Seeds: the refusals were studied (and the solver changed) on seed 7; seed 23, which that work never ran, is
the one reported (the default).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from typing import Any

import numpy as np

from benchmarks.localization_common import ROOM_M, Scene, crb_reference, save
from doanet.common.localization import localize

SIGMA5 = float(np.radians(5.0))
CELLS_2D = [(n, d) for n in (3, 5, 10) for d in (0.05, 0.1, 0.3, 1.0)]
CELLS_3D = [(n, d) for n in (3, 5) for d in (0.1, 0.3, 1.0)]


def near_scene(rng: np.random.Generator, n: int, dist_m: float, dims: int) -> Scene:
    """N sensors uniform in the room, the source ``dist_m`` from sensor 0 in a random direction."""
    sensors = rng.uniform(0.0, ROOM_M, (n, dims))
    u = rng.standard_normal(dims)
    source = sensors[0] + dist_m * u / np.linalg.norm(u)
    off = source - sensors
    az = np.arctan2(off[:, 1], off[:, 0]) + rng.normal(0.0, SIGMA5, n)
    el = None
    if dims == 3:
        el = np.arctan2(off[:, 2], np.hypot(off[:, 0], off[:, 1])) + rng.normal(0.0, SIGMA5, n)
    return Scene(sensors, sensors, source, az, el)


def cell(rng: np.random.Generator, n: int, dist_m: float, dims: int, trials: int) -> dict[str, Any]:
    errors, refs, reasons = [], [], Counter[str]()
    for _ in range(trials):
        sc = near_scene(rng, n, dist_m, dims)
        est = localize(sc.sensors_m, sc.azimuth_rad, SIGMA5, elevation_rad=sc.elevation_rad)
        refs.append(crb_reference(sc, SIGMA5)[0])
        found = bool(np.all(np.isfinite(est.position_m)))
        errors.append(float(np.linalg.norm(est.position_m - sc.source_m)) if found else ROOM_M * np.sqrt(dims))
        if not est.ok:
            reasons[est.reason.split(":")[0]] += 1
    mean, crb = float(np.mean(errors)), float(np.nanmean(refs))
    return {"n_sensors": n, "distance_m": dist_m, "dims": dims, "trials": trials,
            "refused": sum(reasons.values()) / trials, "reasons": dict(reasons),
            "mean_error_m": round(mean, 4), "crb_mean_m": round(crb, 4), "ratio": round(mean / crb, 4)}


def targets(rows: list[dict[str, Any]]) -> list[str]:
    lines = []
    for r in rows:
        if not 0.1 <= r["distance_m"] <= 1.0:
            continue
        ok = r["refused"] <= 0.005 and r["ratio"] <= 1.10
        lines.append(f"{'PASS' if ok else 'FAIL'} {r['dims']}-D N={r['n_sensors']} d={r['distance_m']} m: refused "
                     f"{100 * r['refused']:.2f}% (<= 0.5%), mean/CRB {r['ratio']:.3f} (<= 1.10)")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=23)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    rows = []
    for dims, cells in ((2, CELLS_2D), (3, CELLS_3D)):
        for n, d in cells:
            rows.append(cell(rng, n, d, dims, args.trials))
            r = rows[-1]
            print(f"{dims}-D N={n:2d} d={d:4.2f} m: refused {100 * r['refused']:5.2f}%  mean {r['mean_error_m']:.3f} m"
                  f"  CRB {r['crb_mean_m']:.3f} m  ratio {r['ratio']:.3f}  {r['reasons']}", flush=True)
    lines = targets(rows)
    print("\n" + "\n".join(lines))
    path = save("localization_near", {"trials": args.trials, "seed": args.seed, "sigma_deg": 5.0, "method": "ml",
                                      "cells": rows, "targets": lines, "seconds": time.perf_counter() - t0})
    print(f"saved {path}")


if __name__ == "__main__":
    main()
