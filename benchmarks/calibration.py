"""The sensor-accuracy experiment of thesis 6.2 in simulation: does ``doanet calibrate sigma`` find the spread?

    python -m benchmarks.calibration [--seeds 1] [--bearing-stops 400] [--audio-stops 60]

Two runs per seed, through the command's own code (``services.calibrate.sigma.gather`` and ``analyse``):
rendered checkerboard images detected by the real pose code, and DOAs either from the bearings simulator
(true sigma 5 deg, the thesis' 400 stops) or from the Kinect's microphones simulated in a room (RT60 0.4 s)
through the real DOA pipeline. The figure of merit is the reported sigma against the true spread of the same
run's DOA errors (``reported_vs_true_spread``; 0 is exact). Nothing is tuned here; seed 1 is not the
command's default (0). Saves ``results/calibration.json``.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from benchmarks.localization_common import save
from doanet.common.config import load_config
from doanet.services.calibrate.config import SigmaConfig
from doanet.services.calibrate.sigma import analyse, gather


def run(seed: int, sim_doa: str, stops: int) -> dict[str, Any]:
    """One simulated calibration; its report's headline figures and its wall time."""
    cfg = load_config(SigmaConfig, env={}, overrides={"seed": seed, "sim_doa": sim_doa, "stops": stops,
                                                      "plots": False})
    t0 = time.perf_counter()
    pairs, extra = gather(cfg)
    report = analyse(cfg, pairs, extra)
    return {"seed": seed, "sim_doa": sim_doa, "stops": stops, "boards_found": report["boards_found"],
            "pairs_used": report["used"], "sigma_deg": report["sigma_to_configure"]["sigma_deg"],
            "true_spread_deg": round(report["true_spread_deg"], 3),
            "bias_deg": round(report["e_phi_deg"]["bias"], 3),
            "reported_vs_true_spread": report["reported_vs_true_spread"],
            "seconds": round(time.perf_counter() - t0, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--bearing-stops", type=int, default=400)
    parser.add_argument("--audio-stops", type=int, default=60)
    args = parser.parse_args()
    rows = []
    for seed in args.seeds:
        for sim_doa, stops in (("bearings", args.bearing_stops), ("audio", args.audio_stops)):
            rows.append(run(seed, sim_doa, stops))
            r = rows[-1]
            print(f"seed {seed} {sim_doa:8s} {stops:3d} stops: boards {r['boards_found']}, pairs {r['pairs_used']}, "
                  f"sigma {r['sigma_deg']:.2f} deg vs true spread {r['true_spread_deg']:.2f} deg "
                  f"({100 * r['reported_vs_true_spread']:+.1f}%), bias {r['bias_deg']:+.2f} deg, {r['seconds']} s",
                  flush=True)
    print(f"saved {save('calibration', {'runs': rows})}")


if __name__ == "__main__":
    main()
