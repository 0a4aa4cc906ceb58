"""Multi-source tracking benchmark: doanet's fusion core against Stone Soup JPDA and GNN on identical bearings.

    python -m benchmarks.tracking [--seeds 100 101 102 103 104] [--duration 60] [--only 0 2] [--quick]
    python -m benchmarks.tracking --tuning      # the anchor's parameter search, on tuning seeds 0-2 only

Scenarios (``benchmarks/tracking_scenes.py``, issue 11's table): 5 sensors around an 11 x 9 m area, sources
at 1 m/s on crossing circles, bearings at 10 Hz, sigma 3 deg (5 deg with three sources), Pd 0.9, 0.5 false
bearings per sensor per scan; one to four sources, front/back linear arrays (doanet gets the folded,
ambiguous bearings, Stone Soup the unambiguous ones), one sensor on a moving robot, and 3-D.

doanet runs exactly as the fusion service runs it: ``Fusion`` at its default settings, fed the real
``SensorPose`` and ``DoaFrame`` messages in message-time order (``on_pose`` / ``on_doa`` then ``poll``), and
scored on the ``SourceEstimates`` it publishes (a scan without a message has no estimate). The anchor
(``benchmarks/tracking_anchor.py``) gets one in-process call per scan. CPU per scan is process time of
those calls alone (doanet's message construction is outside its timer; the anchor's timer includes turning the
bearings into Stone Soup ``Detection`` objects). The anchor's ``q`` per scenario is the best of
a small grid on the TUNING seeds (``--tuning`` writes ``tracking_tuning.json``); evaluation seeds never tune.
Metrics (``benchmarks/tracking_metrics.py``): OSPA (c = 2 m, p = 2) per scan, RMSE, ID switches, track
breaks, false tracks, time to confirmation. Saves ``results/tracking.json`` and ``results/tracking.png``.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.localization_common import RESULTS, save
from benchmarks.tracking_metrics import Scan, score
from benchmarks.tracking_scenes import SCAN_S, SCENARIOS, Run, Scenario, generate
from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.services.fusion.core import Fusion, FusionSettings

T0_NS = 1_800_000_000_000_000_000
EVALUATION_SEEDS = (100, 101, 102, 103, 104)
TUNING_SEEDS = (0, 1, 2)
Q_GRID = (0.05, 0.2, 0.5, 1.0)
# Chosen by ``--tuning`` on TUNING_SEEDS (results/tracking_tuning.json): the q of least mean OSPA over the
# tuned scenarios, per association; used in every scenario. JPDA: 0.5 of 0.05-1.0 (1.0 is worse, so the best
# is inside the grid; 2.0 was not run). GNN's search did not finish on the loaded machine; it uses JPDA's q.
TUNED_Q: dict[str, float] = {"jpda": 0.5, "gnn": 0.5}
TRACKERS = ("doanet", "jpda", "gnn")

Estimates = list[tuple[list[int], np.ndarray]]


def run_doanet(run: Run, settings: FusionSettings | None = None) -> tuple[Estimates, float]:
    """The fusion core on the run's messages; per scan (track ids, positions (m, d)) and CPU s per scan.

    ``settings``: the service's defaults unless given (for experiments with the tracker's settings).
    """
    sc = run.scenario
    fusion = Fusion(settings or FusionSettings("bench", dims=sc.dims), Counters(logging.getLogger("bench.tracking")))
    out: Estimates = [([], np.zeros((0, sc.dims))) for _ in run.times_s]
    cpu = 0.0
    for k in range(len(run.times_s)):
        messages = _messages(run, k)
        start = time.process_time()
        emissions = []
        for msg, arrival in messages:
            if isinstance(msg, DoaFrame):
                fusion.on_doa(msg, arrival)
            else:
                fusion.on_pose(msg)
            emissions += fusion.poll(None)
        if k == len(run.times_s) - 1:
            emissions += fusion.flush()
        cpu += time.process_time() - start
        for e in emissions:
            j = int(round((e.estimates.t_ns - T0_NS) / (SCAN_S * 1e9)))
            ids = [s.track_id for s in e.estimates.sources]
            pos = np.array([s.position_m[:sc.dims] for s in e.estimates.sources]).reshape(-1, sc.dims)
            out[j] = (ids, pos)
    return out, cpu / len(run.times_s)


def _messages(run: Run, k: int) -> list[tuple[DoaFrame | SensorPose, int]]:
    """Scan ``k``'s messages in arrival order: every pose at the scan time, the DOAs, then the rover's 30 Hz."""
    from benchmarks.tracking_scenes import sensor_pose

    sc = run.scenario
    t_ns = T0_NS + int(round(run.times_s[k] * 1e9))
    out: list[tuple[DoaFrame | SensorPose, int]] = []
    later: list[tuple[DoaFrame | SensorPose, int]] = []
    for i, s in enumerate(run.scans[k]):
        moving = sc.moving_robot and i == len(run.scans[k]) - 1
        out.append((_pose(s.sensor_id, 3 * k, t_ns, s.position_m, s.yaw_rad, moving), t_ns))
        if moving:
            for j in (1, 2):
                pos, yaw = sensor_pose(sc, i, run.times_s[k] + j * SCAN_S / 3)
                later.append((_pose(s.sensor_id, 3 * k + j, t_ns + j * int(SCAN_S * 1e9) // 3, pos, yaw, True),
                              t_ns + j * int(SCAN_S * 1e9) // 3))
    for s in run.scans[k]:
        el = [None] * len(s.azimuth_rad) if s.elevation_rad is None else [float(e) for e in s.elevation_rad]
        dets = tuple(Detection(float(a), e) for a, e in zip(s.azimuth_rad, el, strict=True))
        frame = DoaFrame(s.sensor_id, k, t_ns, dets, float(np.radians(sc.sigma_deg)),
                         "front_back" if sc.linear else "none")
        out.append((frame, t_ns + 2_000_000))
    return out + later


def _pose(sensor_id: str, seq: int, t_ns: int, position_m: np.ndarray, yaw_rad: float, moving: bool) -> SensorPose:
    p = Pose.from_xy_yaw(float(position_m[0]), float(position_m[1]), yaw_rad, float(position_m[2]))
    return SensorPose(sensor_id, seq, t_ns, p.position_m, p.orientation_xyzw, source="sim" if moving else "static")


def run_anchor(run: Run, association: str, q: float) -> tuple[Estimates, float]:
    """Stone Soup on the same run's unambiguous bearings; per scan (ids, positions) and CPU s per scan."""
    from benchmarks.tracking_anchor import AnchorSettings, StoneSoupTracker

    sc = run.scenario
    tracker = StoneSoupTracker(AnchorSettings(association, q, sc.pd, sc.clutter, float(np.radians(sc.sigma_deg)),
                                              sc.dims))
    out: Estimates = []
    cpu = 0.0
    for k, t in enumerate(run.times_s):
        start = time.process_time()
        ids, pos = tracker.step(float(t), run.scans[k])
        cpu += time.process_time() - start
        out.append((ids, pos))
    return out, cpu / len(run.times_s)


def evaluate(run: Run, estimates: Estimates) -> dict[str, Any]:
    d = run.scenario.dims
    n = run.truth_m.shape[1]
    scans = [Scan(float(t), tuple(range(n)), run.truth_m[k, :, :d], tuple(estimates[k][0]), estimates[k][1])
             for k, t in enumerate(run.times_s)]
    return score(scans)


def one(sc: Scenario, seed: int, duration_s: float, tracker: str, q: float | None = None) -> dict[str, Any]:
    run = generate(sc, seed, duration_s)
    if tracker == "doanet":
        est, cpu = run_doanet(run)
    else:
        est, cpu = run_anchor(run, tracker, q if q is not None else TUNED_Q[tracker])
    return {**evaluate(run, est), "cpu_ms_per_scan": 1e3 * cpu, "seed": seed}


KEYS = ("ospa_m", "rmse_m", "id_switches", "track_breaks", "false_tracks", "track_ids", "time_to_confirm_s",
        "cpu_ms_per_scan")


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean over seeds of every scalar metric, the mean OSPA curve, and the per-seed rows."""
    out: dict[str, Any] = {k: round(float(np.nanmean([r[k] for r in runs])), 4) for k in KEYS}
    out["ospa_curve"] = [round(float(v), 4) for v in np.mean([r["ospa_per_scan"] for r in runs], axis=0)]
    out["per_seed"] = [{k: r[k] for k in (*KEYS, "seed")} for r in runs]
    return out


def benchmark(scenarios: list[Scenario], seeds: tuple[int, ...], duration_s: float,
              trackers: tuple[str, ...], log: Callable[[str], None] = print,
              progress: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Every scenario x tracker over ``seeds``; ``progress`` gets the results so far after each row."""
    out: dict[str, Any] = {}
    for sc in scenarios:
        row = {}
        for tr in trackers:
            row[tr] = summarise([one(sc, s, duration_s, tr) for s in seeds])
            r = row[tr]
            log(f"{sc.name:38s} {tr:7s} OSPA {r['ospa_m']:.3f}  RMSE {r['rmse_m']:.3f}  IDsw {r['id_switches']:.1f}"
                f"  breaks {r['track_breaks']:.1f}  false {r['false_tracks']:.1f}  ids {r['track_ids']:.1f}"
                f"  confirm {r['time_to_confirm_s']:.2f} s  CPU {r['cpu_ms_per_scan']:.2f} ms/scan")
            out[sc.name] = row
            if progress is not None:
                progress(out)
    return out


def tune(scenarios: list[Scenario], duration_s: float) -> dict[str, Any]:
    """The anchor's ``q`` of least mean OSPA over ``scenarios`` x TUNING_SEEDS, per association."""
    out: dict[str, Any] = {}
    for tr in ("jpda", "gnn"):
        grid = {q: float(np.mean([one(sc, s, duration_s, tr, q)["ospa_m"] for sc in scenarios for s in TUNING_SEEDS]))
                for q in Q_GRID}
        best = min(grid, key=lambda q: grid[q])
        out[tr] = {"best_q": best, "ospa_by_q": {str(q): round(v, 4) for q, v in grid.items()}}
        print(f"{tr:5s} best q {best}  {out[tr]['ospa_by_q']}", flush=True)
    return out


def plot(results: dict[str, Any], path_png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.0 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        for tr, r in results[name].items():
            t = np.arange(len(r["ospa_curve"])) * SCAN_S
            ax.plot(t, r["ospa_curve"], lw=0.8, label=f"{tr} ({r['ospa_m']:.2f} m)")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("OSPA (m)")
        ax.set_ylim(0, 2.05)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time (s); mean over evaluation seeds")
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(EVALUATION_SEEDS))
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each run")
    parser.add_argument("--only", type=int, nargs="+", help="scenario indices (0-based) to run")
    parser.add_argument("--trackers", nargs="+", default=list(TRACKERS), choices=TRACKERS)
    parser.add_argument("--tuning", action="store_true", help="tune the anchor on the tuning seeds and stop")
    parser.add_argument("--quick", action="store_true", help="one seed, 8 s, to check that it runs")
    parser.add_argument("--out", default="tracking", help="results name (parts of a split run, see --merge)")
    parser.add_argument("--merge", nargs="+", help="merge these saved parts into tracking.json/png and stop")
    args = parser.parse_args()
    scenarios = [SCENARIOS[i] for i in args.only] if args.only else list(SCENARIOS)
    if args.merge:
        merge(args.merge)
        return
    if args.tuning:
        path = save("tracking_tuning", {"tuning_seeds": list(TUNING_SEEDS), "duration_s": args.duration,
                                        "q_grid": list(Q_GRID), "scenarios": [sc.name for sc in scenarios],
                                        "result": tune(scenarios, args.duration)})
        print(f"saved {path}")
        return
    seeds = tuple(args.seeds[:1]) if args.quick else tuple(args.seeds)
    duration = 8.0 if args.quick else args.duration
    if set(seeds) & set(TUNING_SEEDS):
        print(f"warning: seeds {sorted(set(seeds) & set(TUNING_SEEDS))} are tuning seeds")
    def keep(results: dict[str, Any]) -> Any:
        return save(args.out, {"seeds": list(seeds), "duration_s": duration, "tuned_q": TUNED_Q,
                               "ospa_c_m": 2.0, "ospa_p": 2, "scenarios": results})

    results = benchmark(scenarios, seeds, duration, tuple(args.trackers), progress=keep)
    path = keep(results)
    if args.out == "tracking":
        plot(results, str(RESULTS / "tracking.png"))
    print(f"saved {path}")


def merge(parts: list[str]) -> None:
    """One tracking.json (and PNG) from runs split by scenario (same seeds and duration), parts removed.

    Later parts' rows replace earlier ones' (``--merge tracking new_part`` reruns one tracker's rows).
    """
    import json

    loaded = [json.loads((RESULTS / f"{p}.json").read_text()) for p in parts]
    merged = {k: v for k, v in loaded[0].items()
              if k not in ("machine", "python", "numpy", "scenarios", "provenance", "parts")}
    merged["parts"] = {}  # where each part's rows came from (a merged part brings its own parts)
    for name, part in zip(parts, loaded, strict=True):
        merged["parts"].update(part.get("parts", {}) if "parts" in part else {name: part.get("provenance")})
    merged["scenarios"] = {}
    for part in loaded:  # parts may split by scenario or by tracker: a row gathers its trackers
        for name, row in part["scenarios"].items():
            merged["scenarios"].setdefault(name, {}).update(row)
    order = [sc.name for sc in SCENARIOS if sc.name in merged["scenarios"]]
    merged["scenarios"] = {name: merged["scenarios"][name] for name in order}
    path = save("tracking", merged)
    plot(merged["scenarios"], str(RESULTS / "tracking.png"))
    for p in parts:
        if p != "tracking":  # a saved tracking.json may be a part (keeping rows not rerun): it is the result
            (RESULTS / f"{p}.json").unlink()
    print(f"saved {path} and {RESULTS / 'tracking.png'}")


if __name__ == "__main__":
    main()
